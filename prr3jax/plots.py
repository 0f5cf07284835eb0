"""Figures in the style of the paper's Figs. 2-13, and a drawing of the robot.

Built on :class:`matplotlib.figure.Figure` (no ``pyplot``, so no global figure state); the
``plot_*`` and :func:`draw_robot` functions draw on axes the caller owns.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from matplotlib.figure import Figure

from .kinematics import inverse_kinematics
from .model import LEG_NAMES, RobotParams
from .results import Simulation

if TYPE_CHECKING:
    from .workspace import PeakMap

__all__ = [
    "QUANTITIES",
    "Quantity",
    "caption",
    "figure_stems",
    "plot_legs",
    "quantity_figure",
    "overview_figure",
    "save_example_figures",
    "draw_robot",
    "save_motion_gif",
    "plot_load_map",
    "actuator_map_figure",
    "joint_force_map_figure",
    "save_load_map_figures",
    "convergence_figure",
]


class Quantity(NamedTuple):
    """How a per-leg series is named on a figure; ``#`` in ``symbol`` stands for the leg."""

    symbol: str
    kind: str
    unit: str


QUANTITIES = {
    "f10": Quantity("f_{10}^#", "Actuator forces", "N"),
    "f10y": Quantity("f_{10y}^#", "Joint forces", "N"),
    "m10": Quantity("m_{10}^#", "Joint torques", "N m"),
    "f21x": Quantity("f_{21x}^#", "Joint forces", "N"),
    "f21y": Quantity("f_{21y}^#", "Joint forces", "N"),
    "f32x": Quantity("f_{32x}^#", "Joint forces", "N"),
    "f32y": Quantity("f_{32y}^#", "Joint forces", "N"),
    "p10": Quantity("f_{10}^# v_{10}^#", "Actuator powers", "W"),
    "lam": Quantity(r"\lambda_{10}^#", "Slider displacements", "m"),
}
#: The loads of the paper's Figs. 2-7 (translation) and 8-13 (rotation), in its order.
PAPER_FIGURE_LOADS = ("f10y", "m10", "f21x", "f21y", "f32x", "f32y")
PAPER_FIRST_FIGURE = {"translation": 2, "rotation": 8}
#: Extra figures: the actuator forces and powers reported by the paper's reference [9].
ACTUATOR_FIGURES = {"f10": "actuator_forces", "p10": "actuator_powers"}
LEG_STYLES = (
    {"color": "tab:blue", "linestyle": "-"},
    {"color": "tab:red", "linestyle": "--"},
    {"color": "tab:green", "linestyle": "-."},
)


def _symbol(name: str, leg: str | None = None) -> str:
    symbol = QUANTITIES[name].symbol
    return f"${symbol.replace('#', leg)}$" if leg else f"${symbol.replace('^#', '')}$"


def figure_number(example: str, name: str) -> int | None:
    """The paper's figure number of a load in an example, or None."""
    if example in PAPER_FIRST_FIGURE and name in PAPER_FIGURE_LOADS:
        return PAPER_FIRST_FIGURE[example] + PAPER_FIGURE_LOADS.index(name)
    return None


def caption(name: str, example: str) -> str:
    """The paper's caption, e.g. ``Fig. 2 – Joint forces f10y^A, f10y^B, f10y^C``."""
    text = f"{QUANTITIES[name].kind} " + ", ".join(_symbol(name, leg) for leg in LEG_NAMES)
    number = figure_number(example, name)
    return f"Fig. {number} – {text}" if number else text


def figure_stems(example: str) -> dict[str, str]:
    """File name stems of an example's figures by quantity: ``fig02_f10y`` ... for the paper's
    examples, ``f10y`` ... otherwise, then ``actuator_forces``, ``actuator_powers``, ``overview``."""
    stems = {}
    for name in PAPER_FIGURE_LOADS:
        number = figure_number(example, name)
        stems[name] = f"fig{number:02d}_{name}" if number else name
    stems.update(ACTUATOR_FIGURES)
    stems["overview"] = "overview"
    return stems


def plot_legs(ax, t, values, name: str, *, legend: bool = True) -> None:
    """Plot ``values`` (N, 3) of quantity ``name`` for legs A, B, C against ``t`` [s]."""
    values = np.asarray(values)
    for i, leg in enumerate(LEG_NAMES):
        ax.plot(t, values[:, i], label=_symbol(name, leg), linewidth=1.5, **LEG_STYLES[i])
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{_symbol(name)} [{QUANTITIES[name].unit}]")
    ax.set_xlim(t[0], t[-1])
    ax.grid(True, linewidth=0.5, alpha=0.5)
    if legend:
        ax.legend(loc="best", fontsize="small")


def _fixed_layout(fig: Figure, left: float, right: float, bottom: float, top: float, **spacing) -> None:
    """Margins in inches, fixed: the figures a command writes have known labels, and matplotlib's
    constrained layout (a tight bounding box of every text, before each draw) was about half of
    their drawing time."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(
        left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height, **spacing
    )


def _title(ax, text: str, **kwargs) -> None:
    """An axes title at a fixed height: matplotlib otherwise measures the tick labels at every
    draw to lift the title above any on top (these axes have none there)."""
    ax.set_title(text, fontsize="medium", y=1.0, **kwargs)


def quantity_figure(sim: Simulation, name: str) -> Figure:
    """One quantity of the three legs against time, titled with the paper's caption."""
    fig = Figure(figsize=(6.4, 4.2))
    _fixed_layout(fig, left=0.85, right=0.2, bottom=0.55, top=0.6)
    ax = fig.add_subplot()
    plot_legs(ax, sim.t, sim.series[name], name)
    _title(ax, f"{caption(name, sim.example)}\n{sim.example} example")
    return fig


OVERVIEW_PANELS = ("f10", "f10y", "m10", "f21x", "f21y", "f32x", "f32y", "p10", "lam")


def overview_figure(sim: Simulation, params: RobotParams | None = None) -> Figure:
    """Every load, the actuator power and the slider displacements of one example in a grid;
    with ``params``, beside it a drawing of the robot at the start pose and the path of G."""
    fig = Figure(figsize=(12 if params is None else 16.5, 9))
    _fixed_layout(fig, left=0.8, right=0.25, bottom=0.6, top=0.75, wspace=0.45, hspace=0.25)
    grid = fig.add_gridspec(
        3, 3 if params is None else 4, width_ratios=None if params is None else (1, 1, 1, 1.3)
    )
    if params is not None:
        ax = fig.add_subplot(grid[:, 3])
        draw_robot(ax, params, sim.pose[0])
        ax.plot(sim.pose[:, 0], sim.pose[:, 1], color="tab:orange", linewidth=1.5, label="path of G")
        ax.legend(loc="lower right", fontsize="small")
        _title(ax, f"robot at the start pose (t = {sim.t[0]:.3g} s)")
    axes = grid[:, :3].subgridspec(3, 3, wspace=0.45, hspace=0.25).subplots(sharex=True)
    for ax, name in zip(axes.flat, OVERVIEW_PANELS, strict=True):
        plot_legs(ax, sim.t, sim.series[name], name, legend=name == OVERVIEW_PANELS[0])
        number = figure_number(sim.example, name)
        _title(ax, f"{_symbol(name)}" + (f" (Fig. {number})" if number else ""))
        if ax not in axes[-1]:
            ax.set_xlabel("")
    fig.suptitle(f"3-PRR robot, {sim.example} example: joint loads per leg")
    return fig


def save_example_figures(
    sim: Simulation, directory: Path, fmt: str = "png", dpi: int = 150, *, params: RobotParams | None = None
) -> list[Path]:
    """Write every figure of :func:`figure_stems` into ``directory``; returns the paths. With
    ``params`` the overview includes the robot at the start pose."""
    paths = []
    for name, stem in figure_stems(sim.example).items():
        fig = overview_figure(sim, params) if name == "overview" else quantity_figure(sim, name)
        path = Path(directory) / f"{stem}.{fmt}"
        fig.savefig(path, dpi=dpi, format=fmt)
        paths.append(path)
    return paths


def draw_robot(ax, params: RobotParams, pose, *, color: str = "k", labels: bool = True, lam=None):
    """Draw the robot at ``pose`` = (x, y, phi): guides (the base triangle's edges), sliders
    A1A2, rods A2A3 and the platform A3B3C3 (docs/conventions.md, Frames; eq. 5). The sliders are placed
    by the inverse kinematics (working mode +1), or at ``lam`` when given (an assembly mode of
    :func:`prr3jax.forward_kinematics_all`, in any working mode)."""
    p = params.as_dict()
    pose = np.asarray(pose, dtype=float)
    u = np.stack([np.cos(p["guide_angles"]), np.sin(p["guide_angles"])], -1)
    a0 = p["base_radius"] * np.stack([np.cos(p["base_angles"]), np.sin(p["base_angles"])], -1)
    if lam is None:
        legs = inverse_kinematics(params, pose)
        lam, phi21 = np.asarray(legs.lam), np.asarray(legs.phi21)
        a1 = a0 + lam[:, None] * u
        a2 = a1 + p["slider_length"][:, None] * u
        theta = p["guide_angles"] + math.pi / 6 + phi21
        a3 = a2 + p["rod_length"][:, None] * np.stack([np.cos(theta), np.sin(theta)], -1)
    else:
        a1 = a0 + np.asarray(lam, dtype=float)[:, None] * u
        a2 = a1 + p["slider_length"][:, None] * u
        angle = pose[2] + p["platform_angles"]
        a3 = pose[:2] + p["platform_radius"] * np.stack([np.cos(angle), np.sin(angle)], -1)
    base = np.vstack([a0, a0[:1]])
    ax.plot(base[:, 0], base[:, 1], color="0.6", linewidth=1, zorder=1)
    for i in range(3):
        ax.plot(*np.stack([a1[i], a2[i]]).T, color=color, linewidth=5, solid_capstyle="butt")
        ax.plot(*np.stack([a2[i], a3[i]]).T, color=color, linewidth=2)
    ax.fill(a3[:, 0], a3[:, 1], facecolor=color, alpha=0.15, edgecolor=color, linewidth=1.5)
    ax.plot(*np.concatenate([a2, a3]).T, "o", color=color, markersize=4, markerfacecolor="white")
    ax.plot(pose[0], pose[1], "+", color=color)
    if labels:
        for i, leg in enumerate(LEG_NAMES):
            for k, point in zip((0, 2, 3), (a0[i], a2[i], a3[i]), strict=True):
                ax.annotate(
                    f"${leg}_{k}$", point, xytext=(4, 4), textcoords="offset points", fontsize="small"
                )
    ax.set_aspect("equal")
    ax.set_xlabel("$x_0$ [m]")
    ax.set_ylabel("$y_0$ [m]")


def save_motion_gif(
    sim: Simulation, params: RobotParams, path, *, frames: int = 60, fps: int = 15, dpi: int = 80
) -> Path:
    """An animation of the robot following ``sim`` (at most ``frames`` frames, equally spaced in
    time), with each actuator force ``f10`` drawn as an arrow along its guide at the slider
    (length proportional to the force; the scale is the largest |f10| of the motion), written
    as a GIF with matplotlib's Pillow writer."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    p = params.as_dict()
    u = np.stack([np.cos(p["guide_angles"]), np.sin(p["guide_angles"])], -1)
    a0 = p["base_radius"] * np.stack([np.cos(p["base_angles"]), np.sin(p["base_angles"])], -1)
    f10, lam = np.asarray(sim.series["f10"]), np.asarray(sim.series["lam"])
    fmax = float(np.max(np.abs(f10))) or 1.0
    arrow = 0.5 * float(p["base_radius"]) / fmax  # m per N
    ks = np.unique(np.linspace(0, sim.t.size - 1, min(frames, sim.t.size)).round().astype(int))
    fig = Figure(figsize=(5.5, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    reach = 1.1 * float(p["base_radius"])

    def frame(i):
        k = ks[i]
        ax.cla()
        draw_robot(ax, params, sim.pose[k], labels=False)
        ax.plot(sim.pose[: k + 1, 0], sim.pose[: k + 1, 1], color="tab:orange", linewidth=1)
        for j, leg in enumerate(LEG_NAMES):
            mid = a0[j] + (lam[k, j] + 0.5 * p["slider_length"][j]) * u[j]
            d = f10[k, j] * arrow * u[j]
            ax.annotate(
                "", xy=mid + d, xytext=mid, arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 2}
            )
            ax.annotate(f"{leg}: {f10[k, j]:.1f} N", mid + d, fontsize="x-small", color="tab:red")
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_title(f"{sim.example}: t = {sim.t[k]:.3f} s (red: actuator forces)", fontsize="medium")
        return []

    animation = FuncAnimation(fig, frame, frames=len(ks), blit=False)
    path = Path(path)
    animation.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    return path


def convergence_figure(history, *, objective: str = "objective", unit: str = "", baselines=None) -> Figure:
    """Design optimisation (:func:`prr3jax.design.optimize`): the exact objective and the best
    feasible one against evaluations spent, with ``baselines`` (label -> dict with
    ``evaluations`` and ``best_objective``), and the constraint violation per step."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    ax, axv = fig.subplots(1, 2)
    evals = np.asarray(history["evaluations"])
    ax.plot(evals, history["objective"], color="tab:blue", alpha=0.35, label="iterate (exact)")
    best = history["best_objective"]
    ax.step(evals, best, where="post", color="tab:blue", linewidth=2, label="best feasible (Adam)")
    colors = ("tab:orange", "tab:green", "tab:red", "tab:purple")
    for (label, base), color in zip((baselines or {}).items(), colors, strict=False):
        ax.step(base["evaluations"], base["best_objective"], where="post", color=color, label=label)
    ax.set_xlabel("objective evaluations (gradient step = 2)")
    ax.set_ylabel(f"{objective} [{unit}]" if unit else objective)
    ax.legend(fontsize="small")
    axv.plot(np.arange(len(evals)), history["violation"], color="tab:red")
    axv.set_xlabel("step")
    axv.set_ylabel("max normalised constraint violation")
    for a in (ax, axv):
        a.grid(True, linewidth=0.5, alpha=0.5)
    fig.suptitle("Design sizing: convergence")
    return fig


# -- workspace load maps (prr3jax.workspace) ----------------------------------------------------

#: Margins below which a pose is drawn as near a serial (u.e) or parallel singularity.
SINGULAR_LEVEL = 0.05


def _colour_max(values) -> float:
    """95th percentile of the finite values: near-singular peaks would flatten the colour scale."""
    finite = values[np.isfinite(values)]
    return float(np.percentile(finite, 95)) if finite.size else 1.0


def plot_load_map(ax, peaks: PeakMap, values, *, label: str, vmax=None, unit: str = "N"):
    """Heatmap of ``values`` (nx, ny) on the (x, y) grid of ``peaks``: unreachable points grey,
    the workspace boundary (black), and the curves where the serial margin ``u.e`` (white,
    dotted) or the parallel margin (red, dashed) fall to :data:`SINGULAR_LEVEL`. Returns the mesh."""
    import matplotlib

    x, y = np.asarray(peaks.x), np.asarray(peaks.y)
    values = np.asarray(values)
    vmax = _colour_max(values) if vmax is None else vmax
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.75")
    mesh = ax.pcolormesh(
        x, y, np.ma.masked_invalid(values.T), cmap=cmap, vmin=0, vmax=vmax, shading="nearest"
    )
    if x.size > 1 and y.size > 1:
        curves = (
            (np.asarray(peaks.reachable, float), 0.5, {"colors": "k", "linewidths": 1.2}),
            (np.asarray(peaks.serial_margin), SINGULAR_LEVEL, {"colors": "w", "linestyles": ":"}),
            (np.asarray(peaks.parallel_margin), SINGULAR_LEVEL, {"colors": "tab:red", "linestyles": "--"}),
        )
        for field, level, style in curves:
            field = np.ma.masked_invalid(field.T)
            if field.count() and field.min() < level < field.max():
                ax.contour(x, y, field, levels=[level], **style)
    ax.set_title(label, fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    return mesh


def _map_legend(fig, peaks: PeakMap, ncols: int = 4) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    phi = np.degrees(np.asarray(peaks.phi))
    span = f"in [{phi[0]:g}°, {phi[-1]:g}°]" if phi.size > 1 else f"= {phi[0]:g}°"
    where = f"peak over $\\varphi$ {span}" if phi.size > 1 else f"$\\varphi$ {span}"
    handles = [
        Patch(facecolor="0.75", label="out of reach / singular"),
        Line2D([], [], color="k", label="workspace boundary"),
        Line2D([], [], color="0.5", linestyle=":", label=f"serial margin u·e = {SINGULAR_LEVEL}"),
        Line2D([], [], color="tab:red", linestyle="--", label=f"parallel margin = {SINGULAR_LEVEL}"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=ncols, fontsize="small", title=where)


def actuator_map_figure(peaks: PeakMap, *, title: str = "Peak actuator force $|f_{10}|$") -> Figure:
    """Three heatmaps, legs A, B, C, of the peak actuator force over the workspace (one colour scale)."""
    fig = Figure(figsize=(13, 5), layout="constrained")
    axes = fig.subplots(1, 3, sharex=True, sharey=True)
    act = np.asarray(peaks.actuator)
    vmax = _colour_max(act)
    for i, (ax, leg) in enumerate(zip(axes, LEG_NAMES, strict=True)):
        mesh = plot_load_map(ax, peaks, act[..., i], label=f"leg {leg}: $|f_{{10}}^{leg}|$", vmax=vmax)
    fig.colorbar(mesh, ax=axes, label="$|f_{10}|$ [N]", extend="max", shrink=0.8)
    fig.suptitle(title)
    _map_legend(fig, peaks)
    return fig


def joint_force_map_figure(peaks: PeakMap, *, title: str = "Largest joint force") -> Figure:
    """Heatmap of the largest joint force ``max_i max(|f21_i|, |f32_i|)`` over the workspace."""
    fig = Figure(figsize=(7, 6.2), layout="constrained")
    ax = fig.add_subplot()
    mesh = plot_load_map(ax, peaks, peaks.joint_force, label=r"$\max_i\,(|f_{21}^i|, |f_{32}^i|)$")
    fig.colorbar(mesh, ax=ax, label="joint force [N]", extend="max", shrink=0.8)
    fig.suptitle(title)
    _map_legend(fig, peaks, ncols=2)
    return fig


def save_load_map_figures(peaks: PeakMap, directory, fmt: str = "png", dpi: int = 150) -> list[Path]:
    """Write ``actuator_peak.<fmt>`` and (unless ``peaks`` is an envelope) ``joint_force_peak.<fmt>``."""
    figures = {"actuator_peak": actuator_map_figure(peaks)}
    if peaks.joint_force is not None:
        figures["joint_force_peak"] = joint_force_map_figure(peaks)
    paths = []
    for stem, fig in figures.items():
        path = Path(directory) / f"{stem}.{fmt}"
        fig.savefig(path, dpi=dpi, format=fmt)
        paths.append(path)
    return paths
