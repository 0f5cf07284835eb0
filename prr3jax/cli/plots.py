"""Figures in the style of the paper's Figs. 2-13, and a drawing of the robot.

Built on :class:`matplotlib.figure.Figure` (no ``pyplot``, so no global figure state); the
``plot_*`` and :func:`draw_robot` functions draw on axes the caller owns.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap, LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..analysis.regressor import LOAD_NAMES
from ..core.kinematics import MARGIN, inverse_kinematics
from ..core.model import LEG_NAMES, RobotParams
from ..core.motion import PAPER_EXAMPLES
from ..core.results import Simulation
from .figure_worker import FigureJob, FigureWorker, save_figures

if TYPE_CHECKING:
    from ..analysis.maps import PeakMap

__all__ = [
    "QUANTITIES",
    "Quantity",
    "caption",
    "figure_stems",
    "plot_legs",
    "quantity_figure",
    "overview_figure",
    "example_figure_jobs",
    "save_example_figures",
    "draw_robot",
    "save_motion_gif",
    "plot_load_map",
    "actuator_map_figure",
    "joint_force_map_figure",
    "save_load_map_figures",
    "convergence_figure",
    "map_levels",
    "orientation_range_figure",
    "dexterity_figure",
    "fit_figure",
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
    if legs_coincide(values):  # one visible curve: say the three are there
        box = {"facecolor": "white", "alpha": 0.8, "linewidth": 0}
        ax.text(
            0.03, 0.95, "legs A, B, C coincide", transform=ax.transAxes, va="top", fontsize="small", bbox=box
        )
    if legend:
        ax.legend(loc="best", fontsize="small")


def legs_coincide(values) -> bool:
    """Whether the three legs' curves (``values`` (N, 3)) are the same to rounding."""
    values = np.asarray(values)
    scale = np.nanmax(np.abs(values)) if np.any(np.isfinite(values)) else 0.0
    return bool(np.allclose(values, values[:, :1], rtol=0, atol=1e-9 * scale + 1e-300, equal_nan=True))


def shade_near_singular(ax, sim: Simulation) -> None:
    """Shade the samples ``sim.near_singular`` (their loads are the singularity's), each run of
    them from half a sample before to half a sample after, labelled once for the legend."""
    mask = sim.near_singular
    if mask is None or not np.any(mask):
        return
    t, idx = np.asarray(sim.t), np.flatnonzero(mask)
    cut = np.flatnonzero(np.diff(idx) > 1)
    for k, (a, b) in enumerate(zip(np.r_[idx[0], idx[cut + 1]], np.r_[idx[cut], idx[-1]], strict=True)):
        left = (t[a - 1] + t[a]) / 2 if a > 0 else t[a]
        right = (t[b] + t[b + 1]) / 2 if b < t.size - 1 else t[b]
        label = None if k else "near a singularity"
        ax.axvspan(left, right, color="tab:red", alpha=0.15, linewidth=0, label=label)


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


def motion_name(sim: Simulation) -> str:
    """``rotation example`` for the paper's examples, ``motion my_move`` for a motion file's."""
    return f"{sim.example} example" if sim.example in PAPER_EXAMPLES else f"motion {sim.example}"


def quantity_figure(sim: Simulation, name: str) -> Figure:
    """One quantity of the three legs against time, titled with the paper's caption."""
    fig = Figure(figsize=(7.2, 4.2))
    _fixed_layout(fig, left=0.85, right=1.0, bottom=0.55, top=0.6)
    ax = fig.add_subplot()
    shade_near_singular(ax, sim)
    plot_legs(ax, sim.t, sim.series[name], name, legend=False)
    # beside the axes, never over a curve (it covered leg A's in Figs. 2 and 9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    _title(ax, f"{caption(name, sim.example)}\n{motion_name(sim)}")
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
        if np.ptp(sim.pose[:, :2], axis=0).max() > 1e-9:
            ax.plot(sim.pose[:, 0], sim.pose[:, 1], color="tab:orange", linewidth=1.5, label="path of G")
        else:  # G stands still (the rotation example): a line of one point would not show
            ax.plot(*sim.pose[0, :2], "o", color="tab:orange", label="G (fixed: the platform only turns)")
        ax.legend(loc="lower right", fontsize="small")
        _title(ax, f"robot at the start pose (t = {sim.t[0]:.3g} s)")
    axes = grid[:, :3].subgridspec(3, 3, wspace=0.45, hspace=0.25).subplots(sharex=True)
    for ax, name in zip(axes.flat, OVERVIEW_PANELS, strict=True):
        shade_near_singular(ax, sim)
        plot_legs(ax, sim.t, sim.series[name], name, legend=name == OVERVIEW_PANELS[0])
        number = figure_number(sim.example, name)
        _title(ax, f"{_symbol(name)}" + (f" (Fig. {number})" if number else ""))
        if ax not in axes[-1]:
            ax.set_xlabel("")
    fig.suptitle(f"3-PRR robot, {motion_name(sim)}: joint loads per leg")
    return fig


def example_figure_jobs(
    sim: Simulation, directory: Path, fmt: str = "png", dpi: int = 150, *, params: RobotParams | None = None
) -> list[FigureJob]:
    """The figures of :func:`figure_stems` as jobs for :func:`~prr3jax.cli.figure_worker.save_figures`.
    With ``params`` the overview includes the robot at the start pose; drawing it needs JAX
    (:func:`draw_robot`), so that job stays in the caller's process."""
    jobs = []
    for name, stem in figure_stems(sim.example).items():
        path = Path(directory) / f"{stem}.{fmt}"
        if name == "overview":
            jobs.append(FigureJob(path, overview_figure, (sim, params), fmt, dpi, shareable=params is None))
        else:  # the one series it draws: what a worker is sent
            alone = dataclasses.replace(sim, series={name: sim.series[name]})
            jobs.append(FigureJob(path, quantity_figure, (alone, name), fmt, dpi))
    return jobs


def save_example_figures(
    sim: Simulation,
    directory: Path,
    fmt: str = "png",
    dpi: int = 150,
    *,
    params: RobotParams | None = None,
    worker: FigureWorker | None = None,
) -> list[Path]:
    """Write every figure of :func:`figure_stems` into ``directory``; returns the paths. With
    ``params`` the overview includes the robot at the start pose; with a running ``worker``
    (:class:`~prr3jax.cli.figure_worker.FigureWorker`) the figures are drawn in two processes."""
    return save_figures(example_figure_jobs(sim, directory, fmt, dpi, params=params), worker)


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


def draw_motion_frame(ax, sim: Simulation, params: RobotParams, k: int, *, newton_per_m: float) -> None:
    """Frame ``k`` of :func:`save_motion_gif` on ``ax``: the robot, the path of G so far, each
    actuator force as a red arrow along its guide from the slider's middle (``newton_per_m``
    scales them), each leg's name outside the middle of its guide and the forces' values in
    the title, so that no text covers the sliders, rods or platform."""
    p = params.as_dict()
    u = np.stack([np.cos(p["guide_angles"]), np.sin(p["guide_angles"])], -1)
    a0 = p["base_radius"] * np.stack([np.cos(p["base_angles"]), np.sin(p["base_angles"])], -1)
    f10, lam = np.asarray(sim.series["f10"]), np.asarray(sim.series["lam"])
    reach = 1.1 * float(p["base_radius"])
    ax.cla()
    draw_robot(ax, params, sim.pose[k], labels=False)
    ax.plot(sim.pose[: k + 1, 0], sim.pose[: k + 1, 1], color="tab:orange", linewidth=1)
    for j, leg in enumerate(LEG_NAMES):
        mid = a0[j] + (lam[k, j] + 0.5 * p["slider_length"][j]) * u[j]
        d = f10[k, j] / newton_per_m * u[j]
        ax.annotate("", xy=mid + d, xytext=mid, arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 2})
        # the guide's name outside the middle of its edge: sliders run along the edge (past its
        # ends at times), the rods and platform stay inside
        edge = a0[(j + 1) % 3] - a0[j]
        middle = a0[j] + 0.5 * edge
        out = middle - a0.mean(0)
        where = middle + 0.09 * float(p["base_radius"]) * out / np.linalg.norm(out)
        ax.text(*where, leg, ha="center", va="center", fontsize="small", color="0.3")
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    forces = ", ".join(f"{leg} {f10[k, j]:.1f} N" for j, leg in enumerate(LEG_NAMES))
    ax.set_title(
        f"{sim.example}: t = {sim.t[k]:.3f} s\nactuator forces (red): {forces}",
        fontsize="medium",
    )


def motion_force_scale(sim: Simulation, params: RobotParams) -> float:
    """N per m of the force arrows of :func:`save_motion_gif`: the largest |f10| of the motion
    is drawn half the base radius long."""
    fmax = float(np.max(np.abs(np.asarray(sim.series["f10"])))) or 1.0
    return fmax / (0.5 * float(params.as_dict()["base_radius"]))


def save_motion_gif(
    sim: Simulation, params: RobotParams, path, *, frames: int = 60, fps: int = 15, dpi: int = 80
) -> Path:
    """An animation of the robot following ``sim`` (at most ``frames`` frames, equally spaced in
    time), with each actuator force ``f10`` drawn as an arrow along its guide at the slider
    (length proportional to the force; the scale is the largest |f10| of the motion) and its
    value in the title (:func:`draw_motion_frame`), written as a GIF with matplotlib's Pillow
    writer."""
    # here, not at import: only --animate needs the animation writers
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    newton_per_m = motion_force_scale(sim, params)
    ks = np.unique(np.linspace(0, sim.t.size - 1, min(frames, sim.t.size)).round().astype(int))
    fig = Figure(figsize=(5.5, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()

    def frame(i):
        draw_motion_frame(ax, sim, params, ks[i], newton_per_m=newton_per_m)
        return []

    animation = FuncAnimation(fig, frame, frames=len(ks), blit=False)
    path = Path(path)
    animation.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    return path


def convergence_figure(history, *, objective: str = "objective", unit: str = "", baselines=None) -> Figure:
    """Design optimisation (:func:`prr3jax.analysis.design.optimize`): the exact objective and the best
    feasible one against evaluations spent, with ``baselines`` (label -> dict with
    ``evaluations`` and ``best_objective``), and the constraint violation on the same axis."""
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
    axv.plot(evals, history["violation"], color="tab:red")
    axv.set_xlabel(ax.get_xlabel())
    axv.set_ylabel("max normalised constraint violation")
    for a in (ax, axv):
        a.grid(True, linewidth=0.5, alpha=0.5)
    fig.suptitle("Design sizing: convergence")
    return fig


def pareto_figure(front, *, objective: str = "objective", unit: str = "", baselines=None) -> Figure:
    """The front of :func:`prr3jax.analysis.design.pareto_front`: ``objective`` against the moving mass,
    each design a marker (filled when verified on the dense grid), with ``baselines`` (label ->
    dict with ``moving_mass`` and ``objective`` arrays) drawn alongside."""
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.subplots()
    mass, obj = np.asarray(front["moving_mass"]), np.asarray(front["objective"])
    ax.plot(mass, obj, "-", color="tab:blue", alpha=0.5)
    ok = np.asarray(front.get("verified", np.ones(mass.shape, bool)), bool)
    ax.plot(mass[ok], obj[ok], "o", color="tab:blue", label="Adam, epsilon-constraint (verified)")
    if (~ok).any():
        ax.plot(mass[~ok], obj[~ok], "o", mfc="none", color="tab:red", label="failed the dense check")
    colors = ("tab:orange", "tab:green", "tab:purple")
    for (label, base), color in zip((baselines or {}).items(), colors, strict=False):
        ax.plot(base["moving_mass"], base["objective"], "s--", color=color, mfc="none", label=label)
    ax.set_xlabel("moving mass [kg] (sliders, rods, platform; payload not included)")
    ax.set_ylabel(f"{objective} [{unit}]" if unit else objective)
    ax.grid(True, linewidth=0.5, alpha=0.5)
    ax.legend(fontsize="small")
    ax.set_title("Design sizing: moving mass against peak load")
    return fig


# -- workspace load maps (prr3jax.analysis.maps) ----------------------------------------------------

#: Level of the singular curves of a map that does not record its tolerances (an old PeakMap).
SINGULAR_LEVEL = MARGIN
REGION_STYLE = {"colors": "tab:orange", "linewidths": 2.0}


def map_levels(peaks) -> tuple[float, float]:
    """``(serial, parallel)`` levels of the singular curves: the tolerances the map was flagged
    with (``peaks.tolerances``, the margin rule), else :data:`SINGULAR_LEVEL`."""
    tols = getattr(peaks, "tolerances", None)
    if tols is None:
        return SINGULAR_LEVEL, SINGULAR_LEVEL
    serial, parallel = np.asarray(tols, dtype=float).reshape(-1, 2)[0]
    return float(serial), float(parallel)


def _colour_max(values) -> float:
    """95th percentile of the finite values: near-singular peaks would flatten the colour scale."""
    finite = values[np.isfinite(values)]
    return float(np.percentile(finite, 95)) if finite.size else 1.0


def plot_load_map(
    ax, peaks: PeakMap, values, *, label: str, vmax=None, unit: str = "N", norm=None, cmap=None
):
    """Heatmap of ``values`` (nx, ny) on the (x, y) grid of ``peaks``: points with no usable
    orientation grey, the boundary of the usable poses (black), the outline of the usable region
    that holds the home pose (orange, where ``peaks.region`` is given), and the curves where the
    best orientation's serial margin ``|u.e|`` (white, dotted) or parallel margin (red, dashed)
    falls to the map's tolerances (:func:`map_levels`). ``norm`` / ``cmap``: a matplotlib norm and
    colour map instead of a linear ``[0, vmax]`` viridis. Returns the mesh."""
    x, y = np.asarray(peaks.x), np.asarray(peaks.y)
    values = np.asarray(values)
    cmap = matplotlib.colormaps[cmap or "viridis"].with_extremes(bad="0.75")
    if norm is None:
        vmax = _colour_max(values) if vmax is None else vmax
        scale = {"vmin": 0, "vmax": vmax}
    else:
        scale = {"norm": norm}
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(values.T), cmap=cmap, shading="nearest", **scale)
    serial, parallel = map_levels(peaks)
    if x.size > 1 and y.size > 1:
        curves = [
            (np.asarray(peaks.reachable, float), 0.5, {"colors": "k", "linewidths": 1.2}),
            (np.asarray(peaks.serial_margin), serial, {"colors": "w", "linestyles": ":"}),
            (np.asarray(peaks.parallel_margin), parallel, {"colors": "tab:red", "linestyles": "--"}),
        ]
        if getattr(peaks, "region", None) is not None:
            curves.append((np.asarray(peaks.region, float), 0.5, REGION_STYLE))
        for field, level, style in curves:
            field = np.ma.masked_invalid(field.T)
            if field.count() and field.min() < level < field.max():
                ax.contour(x, y, field, levels=[level], **style)
    ax.set_title(label, fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    return mesh


def _map_legend(fig, peaks: PeakMap, ncols: int = 5) -> None:
    phi = np.degrees(np.asarray(peaks.phi))
    span = f"in [{phi[0]:g}°, {phi[-1]:g}°]" if phi.size > 1 else f"= {phi[0]:g}°"
    where = f"peak over $\\varphi$ {span}" if phi.size > 1 else f"$\\varphi$ {span}"
    region = getattr(peaks, "region", None) is not None
    where += ", over the usable region of the home pose" if region else ", over the whole grid"
    serial, parallel = map_levels(peaks)
    handles = [
        Patch(facecolor="0.75", label="out of reach / within the margin"),
        Line2D([], [], color="k", label="usable poses' boundary"),
        Line2D([], [], color="0.5", linestyle=":", label=f"serial margin |u·e| = {serial:g}"),
        Line2D([], [], color="tab:red", linestyle="--", label=f"parallel margin = {parallel:g}"),
    ]
    if region:
        handles.append(Line2D([], [], color="tab:orange", linewidth=2, label="usable region (home pose)"))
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
    _map_legend(fig, peaks, ncols=3)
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


def _grid_heatmap(ax, x, y, values, *, label: str, norm=None, vmin=None, vmax=None, cmap="viridis"):
    """Heatmap of ``values`` (nx, ny) on an (x, y) grid, NaN grey, with the boundary of its finite
    points (black)."""
    x, y, values = np.asarray(x), np.asarray(y), np.asarray(values)
    colours = matplotlib.colormaps[cmap].with_extremes(bad="0.75")
    scale = {"norm": norm} if norm is not None else {"vmin": vmin, "vmax": vmax}
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(values.T), cmap=colours, shading="nearest", **scale)
    finite = np.isfinite(values).astype(float)
    if x.size > 1 and y.size > 1 and 0 < finite.mean() < 1:
        ax.contour(x, y, finite.T, levels=[0.5], colors="k", linewidths=1.2)
    ax.set_title(label, fontsize="medium")
    ax.set_aspect("equal")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    return mesh


def orientation_range_figure(x, y, rng, *, margin: float = MARGIN, phi0: float = 0.0) -> Figure:
    """Heatmaps of :func:`prr3jax.orientation_range` on the grid ``(x, y)``: the width of the
    usable orientation interval around ``phi0`` and its two ends (degrees); grey where ``phi0``
    itself is not usable."""
    fig = Figure(figsize=(14, 4.8), layout="constrained")
    axes = fig.subplots(1, 3, sharex=True, sharey=True)
    width = np.where(np.asarray(rng.width) > 0, np.degrees(np.asarray(rng.width)), np.nan)
    mesh = _grid_heatmap(axes[0], x, y, width, label="width $\\varphi_{hi} - \\varphi_{lo}$", vmin=0)
    fig.colorbar(mesh, ax=axes[0], label="[deg]", shrink=0.8)
    lo, hi = np.degrees(np.asarray(rng.lo)), np.degrees(np.asarray(rng.hi))
    bound = max(
        float(np.nanmax(np.abs(lo - np.degrees(phi0)), initial=1.0)),
        float(np.nanmax(np.abs(hi - np.degrees(phi0)), initial=1.0)),
    )
    for ax, values, name in (
        (axes[1], lo, "lower end $\\varphi_{lo}$"),
        (axes[2], hi, "upper end $\\varphi_{hi}$"),
    ):
        mesh = _grid_heatmap(
            ax,
            x,
            y,
            values,
            label=name,
            vmin=np.degrees(phi0) - bound,
            vmax=np.degrees(phi0) + bound,
            cmap="coolwarm",
        )
    fig.colorbar(mesh, ax=axes[1:], label="[deg]", shrink=0.8)
    fig.suptitle(f"Orientation workspace: usable $\\varphi$ around {np.degrees(phi0):g}° (margin {margin:g})")
    return fig


def dexterity_figure(dex, phi_index: int = 0, *, cond_max: float = 100.0) -> Figure:
    """Heatmaps of :func:`prr3jax.dexterity_map` at orientation ``phi[phi_index]``: the condition
    number of ``J_L`` (log colour scale from 1, isotropic, to ``cond_max``) and its smallest
    singular value; grey where the pose is not usable at the map's margin."""
    fig = Figure(figsize=(11.5, 4.8), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    cond = np.asarray(dex.condition)[:, :, phi_index]
    smin = np.asarray(dex.min_singular)[:, :, phi_index]
    mesh = _grid_heatmap(
        axes[0],
        dex.x,
        dex.y,
        cond,
        label="condition number $\\kappa(J_L)$",
        norm=LogNorm(1.0, cond_max),
        cmap="viridis_r",
    )
    fig.colorbar(mesh, ax=axes[0], label="$\\kappa$ (1: isotropic)", extend="max", shrink=0.8)
    mesh = _grid_heatmap(
        axes[1], dex.x, dex.y, smin, label="smallest singular value $\\sigma_{min}(J_L)$", vmin=0
    )
    fig.colorbar(mesh, ax=axes[1], label="$\\sigma_{min}$ (0: parallel singularity)", shrink=0.8)
    phi = np.degrees(np.asarray(dex.phi)[phi_index])
    fig.suptitle(
        f"Dexterity at $\\varphi$ = {phi:g}°: $J_L = d\\lambda/d(x, y, L\\varphi)$, L = {dex.length:g} m"
    )
    return fig


# -- capability maps (prr3jax.analysis.capability) -------------------------------------------------------


def _over_phi_title(fig, peaks: PeakMap) -> None:
    """:func:`_map_legend`, titled for a minimum over the orientations (what holds at every one)."""
    _map_legend(fig, peaks, ncols=2)
    phi = np.degrees(np.asarray(peaks.phi))
    span = (
        f"minimum over $\\varphi$ in [{phi[0]:g}°, {phi[-1]:g}°]"
        if phi.size > 1
        else f"$\\varphi$ = {phi[0]:g}°"
    )
    fig.legends[-1].set_title(
        span + ("; grey: an orientation out of reach or within the margin" if phi.size > 1 else "")
    )


#: The binding limits' colours (index of CAPACITY_LIMITS: actuators A, B, C, then slider-rod joints,
#: then rod-platform joints): blues, greens, purples, light to dark by leg, so that none is the
#: grey of the unusable points or a colour of the curves (black, white, red, orange).
BINDING_COLOURS = (
    ("#c6dbef", "#6baed6", "#2171b5"),
    ("#c7e9c0", "#74c476", "#238b45"),
    ("#dadaeb", "#9e9ac8", "#6a51a3"),
)


def binding_colour(k: int) -> str:
    """The colour of binding limit ``k`` (:data:`BINDING_COLOURS`)."""
    return BINDING_COLOURS[k // 3][k % 3]


def capacity_map_figure(
    peaks: PeakMap, payload, binding, *, limits, title: str = "Payload capacity"
) -> Figure:
    """Two panels over the workspace: the largest payload [kg] (``payload`` (nx, ny), the minimum
    over the orientations) and the limit that sets it (``binding`` (nx, ny), an index into
    ``limits``; -1 or NaN payload: none)."""
    fig = Figure(figsize=(13, 6.2), layout="constrained")
    ax, bx = fig.subplots(1, 2, sharex=True, sharey=True)
    payload = np.asarray(payload)
    finite = payload[np.isfinite(payload)]
    vmax = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    mesh = plot_load_map(ax, peaks, payload, label="largest payload", vmax=vmax, unit="kg")
    fig.colorbar(mesh, ax=ax, label="payload [kg]", shrink=0.8)
    binding = np.where(np.isfinite(payload), np.asarray(binding, float), np.nan)
    binding[binding < 0] = np.nan
    used = sorted({int(b) for b in binding[np.isfinite(binding)]})
    plot_load_map(bx, peaks, np.full(binding.shape, np.nan), label="binding limit")
    bx.collections[0].remove()  # the empty heatmap under the curves; the categories go there
    if used:  # one colour per limit that binds somewhere, each labelled
        slot = np.where(np.isfinite(binding), np.searchsorted(used, np.nan_to_num(binding)), np.nan)
        colours = [binding_colour(k) for k in used]
        cmap = ListedColormap(colours).with_extremes(bad="0.75")
        x, y = np.asarray(peaks.x), np.asarray(peaks.y)
        cat = bx.pcolormesh(
            x,
            y,
            np.ma.masked_invalid(slot.T),
            cmap=cmap,
            vmin=-0.5,
            vmax=len(used) - 0.5,
            shading="nearest",
            zorder=0,
        )
        bar = fig.colorbar(cat, ax=bx, ticks=range(len(used)), shrink=0.8, label="binding limit")
        bar.ax.set_yticklabels([limits[k] for k in used])
    fig.suptitle(title)
    _over_phi_title(fig, peaks)
    return fig


def acceleration_map_figure(
    peaks: PeakMap, isotropic, translational, *, title: str = "Acceleration capability"
) -> Figure:
    """Two heatmaps: the platform acceleration reachable in every direction (scaled space
    ``(x'', y'', r phi'')``) and in every direction of the x-y plane, both in m/s^2."""
    fig = Figure(figsize=(13, 6.2), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    values = [np.asarray(isotropic), np.asarray(translational)]
    vmax = max(_colour_max(v) for v in values)
    labels = (
        "every direction of $(\\ddot x, \\ddot y, r\\ddot\\varphi)$",
        "every direction with $\\ddot\\varphi = 0$",
    )
    for ax, v, label in zip(axes, values, labels, strict=True):
        mesh = plot_load_map(ax, peaks, v, label=label, vmax=vmax, unit="m/s^2")
    fig.colorbar(mesh, ax=axes, label="acceleration [m/s$^2$]", extend="max", shrink=0.8)
    fig.suptitle(title)
    _over_phi_title(fig, peaks)
    return fig


def stiffness_map_figure(
    peaks: PeakMap, translational, rotational, direction, *, title: str = "Stiffness", arrows: int = 12
) -> Figure:
    """Two heatmaps over the workspace: the translational stiffness [N/m] (``translational`` (nx,
    ny), the minimum over the orientations) with its softest direction (``direction`` (nx, ny, 2),
    at that orientation) as arrows on a coarse subgrid of about ``arrows`` per axis, and the
    rotational stiffness [N m/rad] (``rotational`` (nx, ny))."""
    fig = Figure(figsize=(13, 6.2), layout="constrained")
    ax, bx = fig.subplots(1, 2, sharex=True, sharey=True)
    translational, rotational = np.asarray(translational), np.asarray(rotational)
    mesh = plot_load_map(
        ax, peaks, translational, label="translational stiffness, softest direction", unit="N/m"
    )
    fig.colorbar(mesh, ax=ax, label="stiffness [N/m]", shrink=0.8)
    x, y, direction = np.asarray(peaks.x), np.asarray(peaks.y), np.asarray(direction)
    si, sj = max(1, x.size // arrows), max(1, y.size // arrows)
    gx, gy = np.meshgrid(x[::si], y[::sj], indexing="ij")
    d = direction[::si, ::sj]
    # a direction has no sense: the arrows are drawn both ways from the point
    for sense in (1, -1):
        ax.quiver(
            gx,
            gy,
            sense * d[..., 0],
            sense * d[..., 1],
            color="w",
            pivot="tail",
            scale=2 * arrows,
            width=0.003,
            headwidth=0,
            headlength=0,
            headaxislength=0,
        )
    mesh = plot_load_map(bx, peaks, rotational, label="rotational stiffness", unit="N m/rad")
    fig.colorbar(mesh, ax=bx, label="stiffness [N m/rad]", shrink=0.8)
    fig.suptitle(title)
    _over_phi_title(fig, peaks)
    return fig


# -- tracking (prr3jax track, notebook 06) ---------------------------------------------------------


def tracking_error_figure(t, error, *, title: str = "Tracking error") -> Figure:
    """The tracking error ``reference - simulated`` (``error`` (N, 3) = x, y in m, phi in rad)
    against time: x and y in mm on the left, phi in mrad on the right."""
    t, error = np.asarray(t), np.asarray(error)
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    left, right = fig.subplots(1, 2)
    left.plot(t, 1e3 * error[:, 0], label="$e_x$", **LEG_STYLES[0])
    left.plot(t, 1e3 * error[:, 1], label="$e_y$", **LEG_STYLES[1])
    left.set(xlabel="t [s]", ylabel="[mm]", title="position error")
    left.legend()
    right.plot(t, 1e3 * error[:, 2], label=r"$e_\varphi$", **LEG_STYLES[2])
    right.set(xlabel="t [s]", ylabel="[mrad]", title="orientation error")
    right.legend()
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.5", linewidth=0.6)
    fig.suptitle(title)
    return fig


def tracking_forces_figure(t, applied, feedforward, *, title: str = "Actuator forces") -> Figure:
    """Per leg, the actuator forces applied by the controller (solid) against the model's
    feedforward along the reference (thin black), ``(N, 3)`` each in N."""
    t, applied, feedforward = np.asarray(t), np.asarray(applied), np.asarray(feedforward)
    fig = Figure(figsize=(11, 3.4), layout="constrained")
    for i, ax in enumerate(fig.subplots(1, 3, sharey=True)):
        leg = LEG_NAMES[i]
        ax.plot(t, applied[:, i], label="applied", **LEG_STYLES[i])
        ax.plot(t, feedforward[:, i], color="k", linewidth=0.8, label="model feedforward")
        ax.set(xlabel="t [s]", title=f"leg {leg}: $f_{{10}}^{leg}$")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.set_ylabel("[N]")
            ax.legend()
    fig.suptitle(title)
    return fig


def fit_figure(t, measured, predicted, rows):
    """Measured against predicted actuator forces per leg (top) and every row's residual per leg
    (bottom): ``fit.png`` of ``prr3jax identify``."""
    fig = Figure(figsize=(12, 6), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True)
    names = [LOAD_NAMES[i] for i in rows]
    for j, leg in enumerate(LEG_NAMES):
        ax = axes[0, j]
        k = names.index(f"actuator_{leg}")
        ax.plot(t, measured[:, k], ".", ms=2, color="0.5", label="measured")
        ax.plot(t, predicted[:, k], "-", color="C0", label="identified model")
        ax.set_title(f"leg {leg}: actuator force $f_{{10}}$ [N]")
        ax.legend(fontsize="small")
        for k, name in enumerate(names):
            if name.endswith(f"_{leg}") or name[:-1].endswith(f"_{leg}"):
                axes[1, j].plot(t, measured[:, k] - predicted[:, k], lw=0.8, label=name)
        axes[1, j].set_title(f"leg {leg}: residuals (measured - predicted)")
        axes[1, j].set_xlabel("t [s]")
        axes[1, j].legend(fontsize="x-small", ncols=2)
    return fig
