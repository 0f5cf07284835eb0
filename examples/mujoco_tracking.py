"""The exported robot in MuJoCo under prr3jax's computed-torque controller (issue 30).

The robot carries a 1.5 kg payload 2 cm off the platform's centre that the controller's model
(the paper's robot) does not know; both MuJoCo and ``prr3jax.simulate_forward`` run it from the
rotation example's start, and the figure shows the two tracking errors, one over the other.

    pip install ".[mujoco]"
    python examples/mujoco_tracking.py [--duration S] [--out FIGURE.png]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import prr3jax as pj  # noqa: E402

jax.config.update("jax_enable_x64", True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="seconds simulated (default 1)")
    parser.add_argument("--out", default="mujoco_tracking.png", help="the figure (default %(default)s)")
    args = parser.parse_args()

    model_params = pj.paper_params()
    robot = pj.with_payload(model_params, 1.5, (0.02, 0.0))
    reference = lambda t: pj.paper_motion(t, "rotation")  # noqa: E731
    control = pj.computed_torque(model_params, reference, kp=400.0, kd=40.0)

    # MuJoCo: the exported robot; the controller is MuJoCo's control callback, so that RK4 calls it
    # at each of its stages (setting data.ctrl once per step would hold it over the step: an
    # O(timestep) error of the closed loop)
    model = mujoco.MjModel.from_xml_string(pj.to_mjcf(robot))
    data = mujoco.MjData(model)
    start = pj.mjcf_state(robot, reference(jnp.asarray(0.0)))
    data.qpos[:], data.qvel[:] = np.asarray(start.qpos), np.asarray(start.qvel)
    jitted = jax.jit(lambda t, pose, vel: control(t, pose, vel))

    def mujoco_control(model, data):
        data.ctrl[:] = np.asarray(jitted(data.time, data.qpos[6:], data.qvel[6:]))

    mujoco.set_mjcb_control(mujoco_control)
    dt = model.opt.timestep
    steps, every = round(args.duration / dt), round(0.01 / dt)
    times, poses = [0.0], [data.qpos[6:].copy()]
    for k in range(steps):
        mujoco.mj_step(model, data)
        if (k + 1) % every == 0:
            times.append(data.time)
            poses.append(data.qpos[6:].copy())
    mujoco.set_mjcb_control(None)
    times, poses = np.array(times), np.array(poses)

    # prr3jax: the same robot and controller, the loop closure exact
    sim = pj.simulate_forward(robot, np.zeros(3), np.zeros(3), jnp.asarray(times), control)
    ref = np.asarray(reference(jnp.asarray(times)).pose)
    err_mujoco, err_prr3jax = ref - poses, ref - np.asarray(sim.motion.pose)
    gap = np.max(np.abs(err_mujoco - err_prr3jax)[:, :2])
    print(f"largest position error: MuJoCo {np.max(np.abs(err_mujoco[:, :2])):.3e} m, "
          f"prr3jax {np.max(np.abs(err_prr3jax[:, :2])):.3e} m; they differ by {gap:.1e} m")  # fmt: skip

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(6, 6))
    for i, (ax, name, unit) in enumerate(zip(axes, ("x", "y", "phi"), ("mm", "mm", "mrad"), strict=True)):
        ax.plot(times, 1e3 * err_prr3jax[:, i], label="prr3jax.simulate_forward", lw=3, alpha=0.5)
        ax.plot(times, 1e3 * err_mujoco[:, i], "--", label="MuJoCo (exported model)")
        ax.set_ylabel(f"{name} error ({unit})")
    axes[0].legend()
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Computed torque, payload unknown to the model: tracking error")
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
