"""Workspace load maps: every joint load of the paper's eqs. (10)-(17) over a grid of poses.

:func:`load_map` evaluates :func:`~prr3jax.inverse_dynamics` and :func:`~prr3jax.diagnostics` on
the grid ``meshgrid(x, y, phi, indexing="ij")`` with the same velocity, acceleration and external
wrench at every point (all ``None``: the static map under gravity). :func:`peak_map` keeps only
the peaks over orientations of each ``(x, y)`` point, so grids of 10^8 poses fit in memory;
:func:`dynamic_envelope` takes, at each pose, the worst actuator force over a set of platform
accelerations. Out-of-reach poses and poses within ``margin`` of a singularity (one rule for
every map and ``prr3jax loadmap --margin``, default :data:`~prr3jax.MARGIN` = 0.05;
docs/conventions.md, Usable poses) are NaN in the loads and flagged in ``diagnostics``;
``LoadMap.reachable`` is reach only, ``PeakMap.reachable`` also excludes flagged poses (a point
with at least one usable orientation).

**Usable region.** Peaks (``LoadMap.peaks()``, ``Envelope.peaks()``, :func:`peak_map`) are over
the usable region that holds the home pose by default, the 4-connected component of the usable
poses around the grid point nearest ``home`` (default the centre), per orientation
(:func:`~prr3jax.usable_region`); ``region="all"`` gives the whole grid's.

**Chunks.** The grid is flattened over ``(x, y)`` and evaluated ``chunk_size`` poses at a time
(whole ``phi`` rows; by default 16 384 poses, less if a ~1 GiB working-memory budget demands), by one compiled
function per chunk shape, so memory stays bounded whatever the grid. The full output of
:func:`load_map` costs about 230 bytes per pose in float64 (2 GB for 10^7 poses); above
``max_output_bytes`` it refuses and points to :func:`peak_map`, whose output is per ``(x, y)``.

**Devices.** The chunks go to ``devices`` (default: this process's, ``jax.local_devices()``;
under ``jax.distributed`` see *Several hosts*) in turn, one chunk in flight on each: every
device computes whole chunks with the same compiled program, so results do not depend on the
number of devices. On a CPU, ``jax.config.update("jax_num_cpu_devices", 2)``
at the start of the program lets each core run its own chunks, which keeps both busier than XLA's
splitting of every kernel between them (``benchmarks/NOTES.md``). The returned arrays are jax
Arrays on a :class:`jax.sharding.Mesh` of the devices, sharded along the first grid axis the
device count divides (else replicated).

**Several hosts.** Under ``jax.distributed`` (``jax.process_count() > 1``), with ``devices``
left ``None`` (every process's devices) or ``jax.devices()``, each process evaluates a contiguous
share of the chunks on its own devices and the chunks are assembled on every process
(:mod:`prr3jax.analysis.distributed`): every process makes the same call and gets the whole map, on its
own devices, bit-identical to the one-process map. ``devices=jax.local_devices()`` computes the
whole grid on the calling process alone. Tested with two processes over loopback
(``tests/analysis/test_distributed.py``); launching on a cluster: README, "Several hosts".
"""

from __future__ import annotations

import collections
import functools
import math
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..core.checks import check_devices, positive_count
from ..core.dynamics import inverse_dynamics, inverse_dynamics_with_diagnostics
from ..core.kinematics import (
    FLAG_OVERFLOW,
    MARGIN,
    Diagnostics,
    check_params,
    diagnostics,
    margin_tolerances,
)
from ..core.model import RobotParams
from ..core.motion import PlatformMotion
from ..core.planar import norm
from ..core.progress import progress as progress_bar
from ..core.results import JointLoads
from .capability import (
    acceleration_capability_with_diagnostics,
    check_limit,
    payload_capacity_with_diagnostics,
)
from .distributed import gather_shares, process_share, split_devices
from .region import HOME, usable_region
from .stiffness import (
    FLAG_NO_EQUILIBRIUM,
    FLAG_UNSTABLE,
    Stiffness,
    check_stiffness,
    deflection_with_diagnostics,
    softest,
)

__all__ = ["LoadMap", "PeakMap", "Envelope", "REGIONS", "load_map", "peak_map", "dynamic_envelope"]

#: What the peaks are taken over: ``"usable"`` (the default), the usable region that holds the
#: home pose (:func:`~prr3jax.usable_region`); ``"all"``, every usable pose of the grid.
REGIONS = ("usable", "all")
__all__ += [
    "CapacityMap",
    "AccelerationMap",
    "capacity_map",
    "acceleration_map",
    "StiffnessMap",
    "stiffness_map",
    "Peak",
]

#: Working memory per pose of a compiled chunk (float64, XLA temporaries included): about 560 B
#: measured with ``compiled.memory_analysis()`` (900 B for a 16-direction envelope), doubled.
BYTES_PER_POSE = 1024
MEMORY_BUDGET = 2**30
#: Default chunk when memory allows: chunks of ~1.6e4 poses keep the temporaries in cache and
#: overlap the host copy of one chunk with the next; measured 3.14 M poses/s against 2.55 with
#: 65 536-pose chunks (500 x 500 x 8 static map, 2-core CI machine, float64, back to back).
CACHE_CHUNK = 16_384
MAX_OUTPUT_BYTES = 4 * 2**30
AXIS = "poses"


# -- results ------------------------------------------------------------------------------------


class PeakMap(NamedTuple):
    """Peaks over the orientations ``phi`` of each ``(x, y)`` point (grid ``(..., nx, ny)``).

    A point counts as reachable if any orientation is usable (every flag clear at the map's
    margin). Peaks are over the usable orientations of each point that lie in the usable region
    (``region``, the default of ``peaks()`` and :func:`peak_map`; ``region`` is then the points
    with at least one orientation in it) or, with ``region="all"``, over all its usable
    orientations (``region`` is None); NaN where there is none. ``actuator`` (..., nx, ny, 3):
    max ``|f10|`` per leg, at orientations ``actuator_phi``; ``joint_force`` (..., nx, ny): the
    largest joint force magnitude ``max_i max(|f21_i|, |f32_i|)``, at ``joint_force_phi``
    (``None`` for an envelope). ``serial_margin``: the best orientation's serial margin,
    ``max_phi min_i |u_i.e_i|`` with a leg out of reach counting 0 (``|u.e|`` falls to 0 at the
    reach boundary, so the field is continuous); ``parallel_margin``: the largest parallel margin
    over the orientations where every leg reaches (NaN where none does). ``tolerances`` (2,):
    the ``(serial_tol, parallel_tol)`` the map was flagged with (the margin rule,
    :func:`~prr3jax.margin_tolerances`); the heatmaps draw their curves at these levels.
    """

    x: jax.Array
    y: jax.Array
    phi: jax.Array
    reachable: jax.Array
    actuator: jax.Array
    actuator_phi: jax.Array
    joint_force: jax.Array | None
    joint_force_phi: jax.Array | None
    serial_margin: jax.Array
    parallel_margin: jax.Array
    tolerances: jax.Array | None = None
    region: jax.Array | None = None


class LoadMap(NamedTuple):
    """Joint loads on the grid ``meshgrid(x, y, phi, indexing="ij")``, shape ``(..., nx, ny, nphi)``
    in front (``...``: designs). NaN loads where ``reachable`` is False or the pose is singular
    (a margin at or below ``tolerances`` = (serial_tol, parallel_tol), the margin rule)."""

    x: jax.Array
    y: jax.Array
    phi: jax.Array
    reachable: jax.Array  # (..., nx, ny, nphi) bool: every leg has an inverse-kinematics root
    loads: JointLoads
    diagnostics: Diagnostics
    tolerances: jax.Array | None = None

    def usable(self) -> np.ndarray:
        """Boolean (..., nx, ny, nphi): the pose is usable by its geometry, every leg reachable
        and every margin above the map's tolerances (an overflow of the loads, which depends on
        the motion, does not cut the region)."""
        return _geometric_usable(self.diagnostics)

    def usable_region(self, home=HOME) -> np.ndarray:
        """Boolean (..., nx, ny, nphi): the usable region of each orientation, the 4-connected
        component of :meth:`usable` that holds the grid point nearest ``home`` = (x, y)
        (:func:`~prr3jax.usable_region`)."""
        return usable_region(self.usable(), self.x, self.y, home)

    def over_orientations(self, values) -> jax.Array:
        """NaN-aware ``max |values|`` over the ``phi`` axis (NaN where no orientation is valid)."""
        return jnp.nanmax(jnp.abs(values), axis=self.reachable.ndim - 1)

    def over_legs(self, values) -> jax.Array:
        """``max |values|`` over the leg axis (which follows the grid axes)."""
        return jnp.max(jnp.abs(values), axis=self.reachable.ndim)

    def joint_force(self) -> jax.Array:
        """Largest joint force magnitude of each pose, ``max_i max(|f21_i|, |f32_i|)`` [N]."""
        return _joint_force(self.loads)

    def peaks(self, phi_index: int | None = None, *, region: str = "usable", home=HOME) -> PeakMap:
        """Peaks over all orientations, or the map at one orientation ``phi[phi_index]``; over
        the usable region that holds ``home`` (``region="usable"``, the default) or over every
        usable pose of the grid (``region="all"``)."""
        m = self if phi_index is None else _select_phi(self, phi_index)
        mask = _region_mask(m, region, home)
        return _peaks(m.x, m.y, m.phi, m.loads.actuator, m.joint_force(), m.diagnostics, mask, m.tolerances)

    def peak(self, load: str = "actuator", leg: int | None = None, *, region: str = "usable", home=HOME):
        """The one number: the largest ``|f10|`` (``load="actuator"``, of leg index ``leg``, or of
        every leg) or joint force (``"joint_force"``) over the usable region that holds ``home``
        (``region="all"``: every usable pose), with where it sits (:class:`Peak`). A peak on the
        region's edge is set by the margin that cuts the region there and moves with the grid."""
        return _map_peak(self, load, leg, _region_mask(self, region, home))


class Peak(NamedTuple):
    """:meth:`LoadMap.peak`: ``value`` [N] at grid ``index`` (i, j, k), pose ``(x, y, phi)``, of
    ``leg`` (index; None for the joint force). ``on_edge``: a 4-neighbour at the same orientation
    lies outside the region the peak is over (``on_grid_edge``: the grid ends there), so the
    value depends on where the margin cuts the region and on the grid's spacing; ``depends_on``
    then names the margin that cuts it (``"serial"`` or ``"parallel"``, the one nearer its
    tolerance), None inside. ``serial_margin`` (min over legs ``|u.e|``) and ``parallel_margin``
    at the peak, and the map's ``tolerances``."""

    value: float
    index: tuple[int, int, int]
    x: float
    y: float
    phi: float
    leg: int | None
    on_edge: bool
    on_grid_edge: bool
    depends_on: str | None
    serial_margin: float
    parallel_margin: float
    tolerances: tuple[float, float] | None

    def describe(self) -> str:
        """One line: the value, where, and whether it sits inside the region or on its edge."""
        phi = np.degrees(self.phi)
        where = f"{self.value:.4g} N at x = {self.x:.4f} m, y = {self.y:.4f} m, phi = {phi:.2f} deg"
        if self.on_edge:
            margin = self.serial_margin if self.depends_on == "serial" else self.parallel_margin
            cut = (
                ""
                if self.tolerances is None
                else f", cut at {self.tolerances[self.depends_on == 'parallel']:g}"
            )
            return (
                f"{where}, on the usable region's edge (the {self.depends_on} margin there is "
                f"{margin:.3g}{cut}): it moves with the margin and the grid spacing"
            )
        if self.on_grid_edge:
            return f"{where}, on the grid's edge: a larger extent may find more"
        return f"{where}, inside the usable region"


def _map_peak(m: LoadMap, load: str, leg, region) -> Peak:
    """:meth:`LoadMap.peak` (a map of one design)."""
    if m.reachable.ndim != 3:
        raise ValueError("peak: a map of stacked designs; take one design's map first")
    if load == "actuator":
        values = np.abs(np.asarray(m.loads.actuator))
        if leg is not None:
            if not (isinstance(leg, int | np.integer) and 0 <= leg < 3):
                raise ValueError(f"leg: expected 0, 1 or 2 (legs A, B, C) or None, got {leg!r}")
            values = values[..., leg : leg + 1]
    elif load == "joint_force":
        values = np.asarray(m.joint_force())[..., None]
        if leg is not None:
            raise ValueError("leg: the joint force is the largest over the legs; give leg=None")
    else:
        raise ValueError(f"load: expected 'actuator' or 'joint_force', got {load!r}")
    usable = np.all(np.asarray(m.diagnostics.flags) == 0, axis=-1)
    inside = usable if region is None else usable & np.asarray(region)
    filled = np.where(inside[..., None] & np.isfinite(values), values, -np.inf)
    if not np.isfinite(filled.max()):
        raise ValueError("peak: no usable pose in the region (another home, or region='all')")
    i, j, k, l_ = np.unravel_index(int(np.argmax(filled)), filled.shape)
    nx, ny, _ = inside.shape
    neighbours = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))]
    on_grid_edge = any(not (0 <= a < nx and 0 <= b < ny) for a, b in neighbours)
    on_edge = any(0 <= a < nx and 0 <= b < ny and not inside[a, b, k] for a, b in neighbours)
    serial = float(np.min(np.asarray(m.diagnostics.serial_margin)[i, j, k]))
    parallel = float(np.asarray(m.diagnostics.parallel_margin)[i, j, k])
    tols = None if m.tolerances is None else tuple(float(t) for t in np.asarray(m.tolerances))
    depends_on = None
    if on_edge:
        s_tol, p_tol = tols if tols is not None else (0.0, 0.0)
        depends_on = "serial" if serial / max(s_tol, 1e-300) <= parallel / max(p_tol, 1e-300) else "parallel"
    return Peak(
        value=float(filled[i, j, k, l_]),
        index=(int(i), int(j), int(k)),
        x=float(np.asarray(m.x)[i]),
        y=float(np.asarray(m.y)[j]),
        phi=float(np.asarray(m.phi)[k]),
        leg=(int(l_) if leg is None else int(leg)) if load == "actuator" else None,
        on_edge=bool(on_edge),
        on_grid_edge=bool(on_grid_edge),
        depends_on=depends_on,
        serial_margin=serial,
        parallel_margin=parallel,
        tolerances=tols,
    )


class Envelope(NamedTuple):
    """Worst case over platform accelerations ``accelerations`` (K, 3), per pose of the grid:
    ``actuator`` (..., nx, ny, nphi, 3) = ``max_k |f10|``, attained for ``accelerations[worst]``."""

    x: jax.Array
    y: jax.Array
    phi: jax.Array
    reachable: jax.Array
    actuator: jax.Array
    worst: jax.Array
    accelerations: jax.Array
    diagnostics: Diagnostics
    tolerances: jax.Array | None = None

    def usable(self) -> np.ndarray:
        """As :meth:`LoadMap.usable`."""
        return _geometric_usable(self.diagnostics)

    def usable_region(self, home=HOME) -> np.ndarray:
        """As :meth:`LoadMap.usable_region`."""
        return usable_region(self.usable(), self.x, self.y, home)

    def peaks(self, phi_index: int | None = None, *, region: str = "usable", home=HOME) -> PeakMap:
        """Peaks of the envelope over all orientations, or at ``phi[phi_index]``; ``region`` and
        ``home`` as in :meth:`LoadMap.peaks`."""
        m = self if phi_index is None else _select_phi(self, phi_index)
        mask = _region_mask(m, region, home)
        return _peaks(m.x, m.y, m.phi, m.actuator, None, m.diagnostics, mask, m.tolerances)


def _geometric_usable(diag: Diagnostics) -> np.ndarray:
    return np.asarray(jnp.all(diag.flags & ~FLAG_OVERFLOW == 0, axis=-1))


def _check_region(region) -> str:
    if region not in REGIONS:
        raise ValueError(f"region: expected one of {REGIONS}, got {region!r}")
    return region


def _region_mask(m, region, home):
    """The usable region of map ``m`` (None for ``region="all"``)."""
    return None if _check_region(region) == "all" else jnp.asarray(m.usable_region(home))


def _select_phi(m, k: int):
    """The map restricted to orientation ``phi[k]`` (keeping a phi axis of length 1)."""
    count = int(np.shape(m.phi)[0])
    if isinstance(k, bool) or not isinstance(k, int | np.integer):
        raise ValueError(f"phi_index: expected an integer index of phi or None, got {k!r}")
    if not -count <= k < count:
        raise ValueError(
            f"phi_index: {k} is out of range for the map's {count} orientations (0 to {count - 1})"
        )
    k = int(k) % count
    lead = m.reachable.ndim - 1
    take = lambda a: jax.lax.slice_in_dim(a, k, k + 1, axis=lead)  # noqa: E731
    keep = ("x", "y", "phi", "accelerations", "tolerances")
    fields = {n: jax.tree.map(take, v) for n, v in m._asdict().items() if n not in keep and v is not None}
    return m._replace(phi=m.phi[k : k + 1], **fields)


def _joint_force(loads: JointLoads) -> jax.Array:
    mag = jnp.maximum(norm(loads.slider_rod), norm(loads.rod_platform))  # overflow-safe magnitudes
    return jnp.max(mag, axis=-1)


def _max_abs(values, axis):
    """NaN-aware ``max |values|`` over ``axis`` (NaN where all are NaN) and its index."""
    a = jnp.abs(values)
    filled = jnp.where(jnp.isnan(a), -jnp.inf, a)
    peak = jnp.max(filled, axis=axis)
    return jnp.where(peak > -jnp.inf, peak, jnp.nan), jnp.argmax(filled, axis=axis)


def _peak_over_phi(values, phi, axis):
    """:func:`_max_abs` over the ``phi`` axis, and the ``phi`` where it occurs (NaN if none)."""
    peak, k = _max_abs(values, axis)
    return peak, jnp.where(jnp.isnan(peak), jnp.nan, phi[k])


def _peaks(x, y, phi, actuator, joint_force, diag: Diagnostics, region=None, tolerances=None) -> PeakMap:
    """Reduce a full map (``phi`` axis at position ``lead = reachable.ndim - 1``) to :class:`PeakMap`,
    the peaks over the usable poses in ``region`` (boolean like the grid; None: the whole grid).

    The margins are reduced over ``phi`` so that the fields stay continuous in ``(x, y)`` (their
    contours are the heatmaps' curves): a minimum over the orientations where every leg reaches,
    as before issue 18, jumps wherever one orientation's reach boundary crosses the grid (next to
    it that orientation's ``|u.e|`` is near 0), and its contours scattered dots and stripes over
    multi-``phi`` heatmaps.
    """
    lead = diag.flags.ndim - 2  # the phi axis
    usable = jnp.all(diag.flags == 0, axis=-1)
    valid = usable if region is None else usable & region
    act, act_phi = _peak_over_phi(jnp.where(valid[..., None], actuator, jnp.nan), phi, lead)
    jf = jf_phi = None
    if joint_force is not None:
        jf, jf_phi = _peak_over_phi(jnp.where(valid, joint_force, jnp.nan), phi, lead)
    serial = jnp.min(jnp.where(diag.reachable, diag.serial_margin, 0.0), axis=-1)  # 0 out of reach
    parallel = jnp.where(jnp.isnan(diag.parallel_margin), -jnp.inf, diag.parallel_margin)
    parallel = jnp.max(parallel, axis=lead)
    return PeakMap(
        x=x,
        y=y,
        phi=phi,
        reachable=jnp.any(usable, axis=lead),
        actuator=act,
        actuator_phi=act_phi,
        joint_force=jf,
        joint_force_phi=jf_phi,
        serial_margin=jnp.max(serial, axis=lead),
        parallel_margin=jnp.where(parallel > -jnp.inf, parallel, jnp.nan),
        tolerances=tolerances,
        region=None if region is None else jnp.any(region, axis=lead),
    )


# -- per-chunk computations (jitted once per shape, by the host-side driver) ---------------------


def _motion(pose, vel, acc) -> PlatformMotion:
    return PlatformMotion(pose, jnp.broadcast_to(vel, pose.shape), jnp.broadcast_to(acc, pose.shape))


def _full(params, pose, vel, acc, wrench, tols):
    serial_tol, parallel_tol = tols
    return inverse_dynamics_with_diagnostics(
        params, _motion(pose, vel, acc), wrench=wrench, serial_tol=serial_tol, parallel_tol=parallel_tol
    )


def _envelope(params, pose, vel, accs, wrench, tols):
    """``max_k |f10|`` over the rows of ``accs`` (K, 3), one ``vmap`` over them."""
    serial_tol, parallel_tol = tols

    def actuator(a):
        motion = _motion(pose, vel, a)
        loads = inverse_dynamics(
            params, motion, wrench=wrench, serial_tol=serial_tol, parallel_tol=parallel_tol
        )
        return loads.actuator, loads.flags & FLAG_OVERFLOW

    forces, overflow = jax.vmap(actuator)(accs)
    peak, worst = _max_abs(forces, 0)
    # a pose whose loads overflow for one of the accelerations has no finite worst case
    overflow = jnp.max(overflow, axis=0)
    diag = diagnostics(params, pose, serial_tol=serial_tol, parallel_tol=parallel_tol)
    return (
        jnp.where(overflow > 0, jnp.nan, peak),
        worst.astype(jnp.int32),
        diag._replace(flags=diag.flags | overflow),
    )


def _peak(params, pose, vel, acc, wrench, tols):
    """:func:`_full` reduced over the ``phi`` axis (-2 of ``pose``) of each (x, y) point."""
    loads, diag = _full(params, pose, vel, acc, wrench, tols)
    return _peaks(None, None, pose[0, :, 2], loads.actuator, _joint_force(loads), diag)._replace(
        x=None, y=None, phi=None
    )


def _usable(params, pose, vel, acc, wrench, tols):
    """Whether each pose is usable by its geometry (reach and margins; no dynamics)."""
    serial_tol, parallel_tol = tols
    flags = diagnostics(params, pose, serial_tol=serial_tol, parallel_tol=parallel_tol).flags
    return jnp.all(flags == 0, axis=-1)


def _peak_in(params, pose, vel, extra, wrench, tols):
    """:func:`_peak` over the poses in a region: ``extra = (acc, region, x, y)`` with ``region``
    the boolean grid (nx, ny, nphi); each chunk finds its rows of it from the poses' exact grid
    coordinates (the axes are strictly increasing and the poses copy their values)."""
    acc, region, xs, ys = extra
    loads, diag = _full(params, pose, vel, acc, wrench, tols)
    mask = region[jnp.searchsorted(xs, pose[:, 0, 0]), jnp.searchsorted(ys, pose[:, 0, 1])]
    peaks = _peaks(None, None, pose[0, :, 2], loads.actuator, _joint_force(loads), diag, mask)
    return peaks._replace(x=None, y=None, phi=None, region=None)


_KERNELS = {"full": _full, "envelope": _envelope, "peak": _peak, "usable": _usable, "peak_in": _peak_in}
#: vmap axes over a design stack, where they are not (0, None, None, None, None, None).
_DESIGN_AXES = {"peak_in": (0, None, None, (None, 0, None, None), None, None)}


@functools.cache
def grid_kernel(kind: str, designs: bool):
    """The per-chunk kernel of a map ``kind`` (a key of ``_KERNELS``), vmapped over the poses and,
    with ``designs``, over stacked designs."""
    fn = _KERNELS[kind]
    if designs:
        fn = jax.vmap(fn, in_axes=_DESIGN_AXES.get(kind, (0, None, None, None, None, None)))
    return jax.jit(fn)


# -- input checks -------------------------------------------------------------------------------


def _check_params(params) -> tuple[RobotParams, bool]:
    params = check_params(params)
    ndim = jnp.ndim(params.platform_mass)
    if ndim > 1:
        raise ValueError(
            f"params: expected one design or a 1-D stack of designs, got batch shape "
            f"{jnp.shape(params.platform_mass)}"
        )
    return params, ndim == 1


def _check_axis(name: str, values, dtype) -> np.ndarray:
    a = np.asarray(values)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name}: expected a non-empty 1-D array of grid values, got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    a = a.astype(dtype)
    if not np.all(np.isfinite(a)):
        raise ValueError(
            f"{name}: non-finite value {a[~np.isfinite(a)][0]!r} at index "
            f"{int(np.flatnonzero(~np.isfinite(a))[0])}"
        )
    if np.any(np.diff(a) <= 0):
        k = int(np.flatnonzero(np.diff(a) <= 0)[0])
        raise ValueError(
            f"{name}: values must be strictly increasing, got {a[k]!r} then {a[k + 1]!r} at index {k + 1}"
        )
    return a


def _check_vector(name: str, value, dtype, shape=(3,)) -> np.ndarray:
    if value is None:
        return np.zeros(shape, dtype)
    a = np.asarray(value)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a.tolist()}")
    return a.astype(dtype)


def _is_real(value) -> bool:
    """A real number (Python or NumPy scalar, or a 0-d real array), not a bool or a string."""
    if isinstance(value, bool | str | bytes) or np.ndim(value) != 0:
        return False
    dtype = np.asarray(value).dtype
    return np.issubdtype(dtype, np.floating) or np.issubdtype(dtype, np.integer)


def _check_output_bytes(max_output_bytes) -> int:
    limit = positive_count(max_output_bytes)
    if limit is None:
        raise ValueError(
            f"max_output_bytes: expected a positive integer number of bytes, got {max_output_bytes!r}"
        )
    return limit


def _refuse_large_output(what: str, nbytes: int, poses: int, max_output_bytes: int, way_out: str) -> None:
    """The output-size guard of :func:`load_map`, :func:`peak_map` and :func:`dynamic_envelope`."""
    if nbytes > max_output_bytes:
        raise ValueError(
            f"x, y, phi: the output of {what} for {poses:,} poses needs {nbytes / 2**30:.1f} GiB, over "
            f"max_output_bytes = {max_output_bytes / 2**30:.1f} GiB; {way_out}"
        )


def _check_devices(devices) -> tuple[list, bool]:
    """This process's devices, and whether the work is split among the processes."""
    local, distributed = split_devices(devices)
    return check_devices(local), distributed


# -- the host-side driver -----------------------------------------------------------------------


class GridPlan(NamedTuple):
    """A map's checked inputs (:func:`plan_grid`), shared by its chunks."""

    params: RobotParams
    designs: bool
    x: np.ndarray
    y: np.ndarray
    phi: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    wrench: np.ndarray
    mesh: Mesh  # this process's devices
    tols: np.ndarray  # (serial_tol, parallel_tol)
    distributed: bool = False  # the chunks are split among the processes of jax.distributed


def plan_grid(
    params, x, y, phi, vel, acc, wrench, devices, serial_tol, parallel_tol, margin=MARGIN
) -> GridPlan:
    """A map's checked inputs, devices and tolerances (the arguments of the public map functions)."""
    params, designs = _check_params(params)
    dtype = jnp.asarray(params.platform_mass).dtype
    axes = [_check_axis(n, v, dtype) for n, v in (("x", x), ("y", y), ("phi", phi))]
    vectors = [_check_vector(n, v, dtype) for n, v in (("vel", vel), ("acc", acc), ("wrench", wrench))]
    local, distributed = _check_devices(devices)
    mesh = Mesh(np.array(local), (AXIS,))
    tols = margin_tolerances(dtype, margin, serial_tol, parallel_tol)
    return GridPlan(params, designs, *axes, *vectors, mesh, np.asarray(tols, dtype), distributed)


def chunk_points(g: GridPlan, chunk_size, per_pose: int) -> int:
    """(x, y) points per chunk: ``chunk_size`` poses (default from the memory budget shared by one
    chunk in flight per device), whole phi rows, a multiple of 64. Split among processes, the
    default is the same on all of them (set by the process with the most devices)."""
    ndev = g.mesh.devices.size
    if g.distributed:
        ndev = max(collections.Counter(d.process_index for d in jax.devices()).values())
    if chunk_size is None:  # one chunk in flight per device
        chunk_size = min(MEMORY_BUDGET // (BYTES_PER_POSE * per_pose * ndev), CACHE_CHUNK)
    elif positive_count(chunk_size) is None:
        raise ValueError(
            f"chunk_size: expected a positive integer number of poses or None, got {chunk_size!r}"
        )
    points = min(max(1, int(chunk_size) // g.phi.size), g.x.size * g.y.size)
    # whole SIMD blocks: the same code path (no scalar remainder loop) computes every pose
    block = 64
    return -(-points // block) * block


@functools.partial(jax.jit, static_argnums=4)
def _grid_poses(x, y, phi, start, points: int):
    """Poses of (x, y) points ``start .. start + points - 1`` of the flattened grid (the last
    point repeated past its end) at every ``phi``: ``(points, nphi, 3)``, built on the device."""
    idx = jnp.minimum(start + jnp.arange(points), x.size * y.size - 1)
    ix, iy = jnp.divmod(idx, y.size)
    shape = (points, phi.size)
    return jnp.stack(
        [
            jnp.broadcast_to(x[ix, None], shape),
            jnp.broadcast_to(y[iy, None], shape),
            jnp.broadcast_to(phi, shape),
        ],
        axis=-1,
    )


#: Alignment of the host result arrays: a CPU device takes a 64-byte aligned array without a copy.
HOST_ALIGNMENT = 64


def _host_empty(shape, dtype) -> np.ndarray:
    """``np.empty(shape, dtype)`` starting on a :data:`HOST_ALIGNMENT` boundary, so that placing
    the finished map on a CPU device (:func:`_lay_out`) shares its memory instead of copying it."""
    dtype = np.dtype(dtype)
    nbytes = math.prod(shape) * dtype.itemsize
    raw = np.empty(nbytes + HOST_ALIGNMENT, np.uint8)
    start = -raw.ctypes.data % HOST_ALIGNMENT
    return raw[start : start + nbytes].view(dtype).reshape(shape)


def _evaluate(g: GridPlan, kind: str, extra, chunk_size, show, per_pose: int = 1, guard=None):
    """Run kernel ``kind`` over the grid in chunks; host arrays ``(designs?, nx, ny, ...)``.
    ``guard(nbytes)`` sees the size of those arrays before they are allocated (and may refuse).

    Each chunk's poses are built on its device and its results copied into one preallocated host
    array per output; JAX dispatches asynchronously, so the devices compute the next chunks while
    the host copies an earlier one out (two chunks queued per device). Under ``g.distributed``
    this process computes its share of the chunks (:func:`~prr3jax.analysis.distributed.process_share`)
    and the shares are gathered on every process, so any kernel run here is multi-process.
    """
    nx, ny, nphi = g.x.size, g.y.size, g.phi.size
    ndesigns = jnp.shape(g.params.platform_mass)[0] if g.designs else 1
    points = chunk_points(g, chunk_size, per_pose * ndesigns)
    devices = list(g.mesh.devices.flat)
    args = [jax.device_put((g.params, g.vel, extra, g.wrench, g.tols), d) for d in devices]
    axes = [jax.device_put((g.x, g.y, g.phi), d) for d in devices]
    fn = grid_kernel(kind, g.designs)
    total = nx * ny
    chunks = range(0, total, points)
    share = process_share(len(chunks)) if g.distributed else range(len(chunks))
    starts = chunks[share.start : share.stop]
    span = lambda s: (min(s.start * points, total), min(s.stop * points, total))  # noqa: E731
    first, stop = span(share)  # this process's points
    lead = int(g.designs)

    def run(k, start):
        d = k % len(devices)
        p, v, e, w, t = args[d]
        result = fn(p, _grid_poses(*axes[d], np.int32(start), points), v, e, w, t)
        for leaf in jax.tree.leaves(result):
            leaf.copy_to_host_async()  # starts as soon as the chunk is computed (GPU, TPU)
        return start, result

    pose_shape = jax.ShapeDtypeStruct((points, nphi, 3), g.x.dtype)
    shapes = jax.eval_shape(fn, args[0][0], pose_shape, *args[0][1:])
    if guard is not None:
        guard(sum(math.prod(s.shape) // points * total * s.dtype.itemsize for s in jax.tree.leaves(shapes)))
    local = stop - first
    out = jax.tree.map(
        lambda s: _host_empty(s.shape[:lead] + (local,) + s.shape[lead + 1 :], s.dtype), shapes
    )

    def store(start, result):
        n = min(points, total - start)
        head = (slice(None),) * lead
        for o, r in zip(jax.tree.leaves(out), jax.tree.leaves(result), strict=True):
            o[head + (slice(start - first, start - first + n),)] = np.asarray(r)[head + (slice(0, n),)]

    pending = collections.deque()
    show = show if jax.process_index() == 0 else False  # one bar, on process 0
    done = progress_bar(starts, total=len(starts), desc=f"load map ({kind})", enable=show)
    dispatched = iter(enumerate(starts))
    for _ in done:  # one step per chunk stored, so the bar counts finished chunks
        while len(pending) < 2 * len(devices):
            nxt = next(dispatched, None)
            if nxt is None:
                break
            pending.append(run(*nxt))
        store(*pending.popleft())
    if g.distributed:
        shares = [span(process_share(len(chunks), p)) for p in range(jax.process_count())]
        counts = [b - a for a, b in shares]
        out = gather_shares(out, counts, axis=lead)
    return jax.tree.map(lambda o: o.reshape(o.shape[:lead] + (nx, ny) + o.shape[lead + 1 :]), out)


def _lay_out(tree, g: GridPlan):
    """Host arrays as jax Arrays on the mesh, sharded along the first grid axis the device count
    divides (x, y or phi), else replicated."""
    ndev, lead = g.mesh.devices.size, int(g.designs)
    sizes = (g.x.size, g.y.size, g.phi.size)

    def put(a):
        spec = [None] * a.ndim
        for k, n in enumerate(sizes):
            if lead + k < a.ndim and a.shape[lead + k] == n and n % ndev == 0:
                spec[lead + k] = AXIS
                break
        return jax.device_put(a, NamedSharding(g.mesh, PartitionSpec(*spec)))

    return jax.tree.map(put, tree)


def _axes(g: GridPlan):
    return jax.device_put((g.x, g.y, g.phi), NamedSharding(g.mesh, PartitionSpec()))


def load_map(
    params: RobotParams,
    x,
    y,
    phi,
    *,
    vel=None,
    acc=None,
    wrench=None,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
    max_output_bytes: int = MAX_OUTPUT_BYTES,
    margin: float = MARGIN,
    serial_tol: float | None = None,
    parallel_tol: float | None = None,
) -> LoadMap:
    """All joint loads (eqs. 10-17) on the grid ``meshgrid(x, y, phi, indexing="ij")``.

    ``x``, ``y`` [m] and ``phi`` [rad] are strictly increasing 1-D axes; ``vel``, ``acc``
    (``(3,)`` = (x', y', phi'), (x'', y'', phi'')) and ``wrench`` (``(3,)`` = (Fx, Fy, Mz about
    G)) are the same at every point (``None``: zero, so the static map under gravity). A stack of
    designs (``params.platform_mass.ndim == 1``) gives maps with a leading design axis.
    ``chunk_size`` poses are evaluated at a time (default: 16 384, within a ~1 GiB budget); ``progress``
    shows a bar over chunks (``None``: when there are several). Outputs above
    ``max_output_bytes`` raise ``ValueError``: use :func:`peak_map` for such grids.
    ``margin`` (default :data:`~prr3jax.MARGIN` = 0.05, as ``prr3jax loadmap --margin``): poses
    whose serial margin ``|u.e|`` or parallel margin (docs/conventions.md, Usable poses) is at or
    below it are flagged and NaN, so that the huge loads next to the singular curves do not
    dominate the map; 0 keeps every pose above rounding noise (:func:`~prr3jax.default_tolerances`).
    ``serial_tol`` / ``parallel_tol``, where given, override the margin for that measure (the
    low-level rule of :func:`~prr3jax.margin_tolerances`). Poses whose loads overflow are flagged
    ``FLAG_OVERFLOW`` and NaN. ``LoadMap.peaks()`` reports over the usable region that holds the
    home pose (``region="all"``: the whole grid).
    """
    max_output_bytes = _check_output_bytes(max_output_bytes)
    g = plan_grid(params, x, y, phi, vel, acc, wrench, devices, serial_tol, parallel_tol, margin)
    per_pose = 25 * g.x.dtype.itemsize + 2 * 3 * 4 + 3  # 25 floats, two int32 flag triples, reach
    size = g.x.size * g.y.size * g.phi.size * (jnp.shape(g.params.platform_mass)[0] if g.designs else 1)
    if size * per_pose > max_output_bytes:
        raise ValueError(
            f"x, y, phi: a full map of {size:,} poses needs {size * per_pose / 2**30:.1f} GiB, over "
            f"max_output_bytes = {max_output_bytes / 2**30:.1f} GiB; use peak_map() for the peaks over "
            "orientations, or a coarser grid"
        )
    loads, diag = _lay_out(_evaluate(g, "full", g.acc, chunk_size, progress), g)
    return LoadMap(*_axes(g), jnp.all(diag.reachable, axis=-1), loads, diag, jnp.asarray(g.tols))


def peak_map(
    params: RobotParams,
    x,
    y,
    phi,
    *,
    vel=None,
    acc=None,
    wrench=None,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
    margin: float = MARGIN,
    serial_tol: float | None = None,
    parallel_tol: float | None = None,
    max_output_bytes: int = MAX_OUTPUT_BYTES,
    region: str = "usable",
    home=HOME,
) -> PeakMap:
    """``load_map(...).peaks(region=region, home=home)`` without holding the full map: the peaks
    over ``phi`` of each ``(x, y)`` point are taken chunk by chunk, so the output is per ``(x, y)``
    point only (about 80 bytes per point in float64); above ``max_output_bytes`` it raises
    ``ValueError``. ``margin``, ``serial_tol``, ``parallel_tol`` as in :func:`load_map`.

    ``region="usable"`` (default): peaks over the usable region that holds the grid point nearest
    ``home`` = (x, y), per orientation (:func:`~prr3jax.usable_region`); a first, cheaper pass
    (geometry only) finds the region, which costs one byte per pose of host and device memory;
    ``region="all"``: over every usable pose of the grid, in one pass.
    """
    max_output_bytes = _check_output_bytes(max_output_bytes)
    g = plan_grid(params, x, y, phi, vel, acc, wrench, devices, serial_tol, parallel_tol, margin)

    def guard(nbytes):
        _refuse_large_output(
            "peak_map()",
            nbytes,
            g.x.size * g.y.size * g.phi.size,
            max_output_bytes,
            "use a coarser x-y grid, or split x into parts (one call each)",
        )

    mask = None
    if _check_region(region) == "usable":
        # refused before any work: the usable grid, its region and the peaks' output
        peak_bytes = _peak_output_bytes(g)
        usable = _evaluate(
            g, "usable", g.acc, chunk_size, progress, guard=lambda n: guard(2 * n + peak_bytes)
        )
        mask = usable_region(usable, g.x, g.y, home)

    if mask is None:
        out = _evaluate(g, "peak", g.acc, chunk_size, progress, guard=guard)
    else:
        extra = (g.acc, mask, g.x, g.y)
        out = _evaluate(g, "peak_in", extra, chunk_size, progress, guard=guard)
        out = out._replace(region=mask.any(axis=-1))
    out = _lay_out(out, g)
    return out._replace(x=_axes(g)[0], y=_axes(g)[1], phi=_axes(g)[2], tolerances=jnp.asarray(g.tols))


def _peak_output_bytes(g: GridPlan) -> int:
    """Bytes of the output of :func:`peak_map` for grid ``g`` (from the kernel's shapes)."""
    pose = jax.ShapeDtypeStruct((1, g.phi.size, 3), g.x.dtype)
    shapes = jax.eval_shape(grid_kernel("peak", g.designs), g.params, pose, g.vel, g.acc, g.wrench, g.tols)
    per_point = sum(math.prod(s.shape) * s.dtype.itemsize for s in jax.tree.leaves(shapes))
    return per_point * g.x.size * g.y.size


def dynamic_envelope(
    params: RobotParams,
    x,
    y,
    phi,
    *,
    acc_magnitude: float,
    directions=16,
    vel=None,
    wrench=None,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
    margin: float = MARGIN,
    serial_tol: float | None = None,
    parallel_tol: float | None = None,
    max_output_bytes: int = MAX_OUTPUT_BYTES,
) -> Envelope:
    """Worst actuator force per leg over platform accelerations of magnitude ``acc_magnitude``.

    ``directions`` is a number K of unit directions ``(cos 2 pi k/K, sin 2 pi k/K, 0)`` in the
    (x'', y'') plane, or an array (K, 3) of directions (x'', y'', phi'') taken as given (so an
    angular part is in rad/s^2 per m/s^2). The accelerations ``acc_magnitude * directions`` are
    evaluated in one ``vmap`` inside each chunk. Outputs (per pose, about 100 bytes in float64)
    above ``max_output_bytes`` raise ``ValueError``. ``margin``, ``serial_tol``, ``parallel_tol``
    as in :func:`load_map`.
    """
    max_output_bytes = _check_output_bytes(max_output_bytes)
    g = plan_grid(params, x, y, phi, vel, None, wrench, devices, serial_tol, parallel_tol, margin)
    if not (np.ndim(acc_magnitude) == 0 and np.isfinite(acc_magnitude) and acc_magnitude >= 0):
        raise ValueError(f"acc_magnitude: expected a finite number >= 0 [m/s^2], got {acc_magnitude!r}")
    if isinstance(directions, int | np.integer) and not isinstance(directions, bool):
        if directions < 1:
            raise ValueError(f"directions: expected a number >= 1 or an array (K, 3), got {directions}")
        angle = 2 * math.pi * np.arange(directions) / directions
        directions = np.stack([np.cos(angle), np.sin(angle), np.zeros(directions)], axis=-1)
    d = np.asarray(directions)
    if d.ndim != 2 or d.shape[0] == 0:
        raise ValueError(f"directions: expected a number or an array (K, 3), got shape {d.shape}")
    accs = _check_vector("directions", d, g.x.dtype, (d.shape[0], 3)) * g.x.dtype.type(acc_magnitude)
    work = max(1, len(accs) // 8)  # working memory per pose, in units of BYTES_PER_POSE

    def guard(nbytes):
        _refuse_large_output(
            "dynamic_envelope()",
            nbytes,
            g.x.size * g.y.size * g.phi.size,
            max_output_bytes,
            "use a coarser grid, or split x into parts (one call each)",
        )

    act, worst, diag = _lay_out(_evaluate(g, "envelope", accs, chunk_size, progress, work, guard), g)
    return Envelope(
        *_axes(g), jnp.all(diag.reachable, axis=-1), act, worst, jnp.asarray(accs), diag, jnp.asarray(g.tols)
    )


# -- capability maps: prr3jax.analysis.capability on the grid --------------------------------------------


class CapacityMap(NamedTuple):
    """:func:`capacity_map`: per pose of ``meshgrid(x, y, phi, indexing="ij")`` (``(..., nx, ny,
    nphi)``), the largest ``payload`` [kg] within the limits (NaN at flagged poses, 0 where the robot
    without payload already exceeds a limit, ``feasible`` False), the limit that ``binding`` sets
    (index in :data:`~prr3jax.analysis.capability.CAPACITY_LIMITS`, -1 at flagged poses)."""

    x: jax.Array
    y: jax.Array
    phi: jax.Array
    reachable: jax.Array
    payload: jax.Array
    binding: jax.Array
    feasible: jax.Array
    diagnostics: Diagnostics

    def over_orientations(self, *, every: bool = True) -> jax.Array:
        """The payload carried at every orientation of the grid at each ``(x, y)`` point [kg]: the
        minimum over the ``phi`` axis, NaN where some orientation is flagged (out of reach, within
        the margin of a singularity): a point that cannot take a required orientation carries
        nothing there, and the minimum over the others alone would jump up where one drops out.
        ``every=False``: the minimum over the valid orientations only (NaN where none is)."""
        return _over_phi(self.payload, self.reachable.ndim - 1, every)


class AccelerationMap(NamedTuple):
    """:func:`acceleration_map`: :class:`~prr3jax.AccelerationCapability` per pose of the grid
    (``(..., nx, ny, nphi)``; directions ``(..., nx, ny, nphi, 3)``), NaN at flagged poses."""

    x: jax.Array
    y: jax.Array
    phi: jax.Array
    reachable: jax.Array
    isotropic: jax.Array
    worst_direction: jax.Array
    binding: jax.Array
    best: jax.Array
    best_direction: jax.Array
    translational: jax.Array
    angular: jax.Array
    feasible: jax.Array
    diagnostics: Diagnostics

    def over_orientations(self, values=None, *, every: bool = True) -> jax.Array:
        """The minimum over the ``phi`` axis of ``values`` (default ``isotropic``): the acceleration
        reachable at every orientation of the grid, NaN where some orientation is flagged (as
        :meth:`CapacityMap.over_orientations`); ``every=False``: over the valid ones only."""
        return _over_phi(self.isotropic if values is None else values, self.reachable.ndim - 1, every)


def _over_phi(values, axis, every: bool):
    """Minimum over the orientations: NaN if any is NaN (``every``), else over the finite ones.
    Written out: XLA's CPU min may drop NaN (fast min/max), so ``jnp.min`` alone would not do."""
    low = _nan_min(values, axis)
    return jnp.where(jnp.any(jnp.isnan(values), axis=axis), jnp.nan, low) if every else low


def _nan_min(values, axis):
    filled = jnp.where(jnp.isnan(values), jnp.inf, values)
    low = jnp.min(filled, axis=axis)
    return jnp.where(jnp.all(jnp.isnan(values), axis=axis), jnp.nan, low)


def _capacity(params, pose, vel, extra, wrench, tols):
    acc, force_limit, joint_force_limit, com, inertia = extra
    cap, diag = payload_capacity_with_diagnostics(
        params,
        pose,
        force_limit=force_limit,
        payload_com=com,
        payload_inertia=inertia,
        vel=vel,
        acc=acc,
        wrench=wrench,
        joint_force_limit=joint_force_limit,
        serial_tol=tols[0],
        parallel_tol=tols[1],
    )
    return cap._replace(flags=None), diag


def _acceleration(params, pose, vel, extra, wrench, tols):
    force_limit, mass, com, inertia, length = extra
    cap, diag = acceleration_capability_with_diagnostics(
        params,
        pose,
        force_limit=force_limit,
        vel=vel,
        payload_mass=mass,
        payload_com=com,
        payload_inertia=inertia,
        wrench=wrench,
        length=length,
        serial_tol=tols[0],
        parallel_tol=tols[1],
    )
    return cap._replace(flags=None), diag


_KERNELS.update(capacity=_capacity, acceleration=_acceleration)


def _limit(name: str, value, dtype, shapes) -> np.ndarray:
    try:
        return np.asarray(check_limit(name, value, shapes), dtype)
    except TypeError as exc:
        raise ValueError(str(exc)) from exc


def _nonneg(name: str, value, dtype, unit: str) -> np.ndarray:
    if not (_is_real(value) and np.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: expected a finite number >= 0 [{unit}], got {value!r}")
    return np.asarray(value, dtype)


def _output_guard(what: str, g: GridPlan, max_output_bytes: int):
    def guard(nbytes):
        _refuse_large_output(
            what,
            nbytes,
            g.x.size * g.y.size * g.phi.size,
            max_output_bytes,
            "use a coarser grid, or split x into parts (one call each)",
        )

    return guard


def capacity_map(
    params: RobotParams,
    x,
    y,
    phi,
    *,
    force_limit,
    payload_com=(0.0, 0.0),
    payload_inertia: float = 0.0,
    vel=None,
    acc=None,
    wrench=None,
    joint_force_limit=None,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
    margin: float = MARGIN,
    serial_tol: float | None = None,
    parallel_tol: float | None = None,
    max_output_bytes: int = MAX_OUTPUT_BYTES,
) -> CapacityMap:
    """The largest payload [kg] at every pose of the grid within the force limits.

    :func:`~prr3jax.payload_capacity` (closed form, ``loads = a + b m``) on the grid of
    :func:`load_map`, chunked, on ``devices``, over a stack of designs in the same way.
    ``force_limit`` [N]: every ``|f10_i|`` (scalar or ``(3,)`` per leg); ``joint_force_limit``,
    where given, every ``|f21_i|``, ``|f32_i|`` (scalar, ``(3,)`` or ``(2, 3)``). The payload sits
    at ``payload_com`` (platform frame) with ``payload_inertia`` [kg m^2]; ``vel``, ``acc`` and
    ``wrench`` are the same at every pose (None: the static capacity under gravity). The map is
    computed on the host in chunks, so it is not differentiable; differentiate
    :func:`~prr3jax.payload_capacity` at the poses a design must serve. ``margin``, ``serial_tol``,
    ``parallel_tol`` as in :func:`load_map`.
    """
    max_output_bytes = _check_output_bytes(max_output_bytes)
    g = plan_grid(params, x, y, phi, vel, acc, wrench, devices, serial_tol, parallel_tol, margin)
    dtype = g.x.dtype
    extra = (
        g.acc,
        _limit("force_limit", force_limit, dtype, ((), (3,))),
        None
        if joint_force_limit is None
        else _limit("joint_force_limit", joint_force_limit, dtype, ((), (3,), (2, 3))),
        _check_vector("payload_com", payload_com, dtype, (2,)),
        _nonneg("payload_inertia", payload_inertia, dtype, "kg m^2"),
    )
    guard = _output_guard("capacity_map()", g, max_output_bytes)
    cap, diag = _lay_out(_evaluate(g, "capacity", extra, chunk_size, progress, 2, guard), g)
    return CapacityMap(*_axes(g), jnp.all(diag.reachable, axis=-1), *cap[:3], diag)


def acceleration_map(
    params: RobotParams,
    x,
    y,
    phi,
    *,
    force_limit,
    vel=None,
    payload_mass: float = 0.0,
    payload_com=(0.0, 0.0),
    payload_inertia: float = 0.0,
    wrench=None,
    length: float | None = None,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
    margin: float = MARGIN,
    serial_tol: float | None = None,
    parallel_tol: float | None = None,
    max_output_bytes: int = MAX_OUTPUT_BYTES,
) -> AccelerationMap:
    """:func:`~prr3jax.acceleration_capability` (closed forms) at every pose of the grid of
    :func:`load_map`, chunked like it: the platform accelerations reachable within ``force_limit``
    [N] at velocity ``vel`` (None: rest) carrying ``payload_mass`` [kg] at ``payload_com``, angular
    accelerations scaled by ``length`` [m] (None: the platform radius). ``margin``, ``serial_tol``,
    ``parallel_tol`` as in :func:`load_map`."""
    max_output_bytes = _check_output_bytes(max_output_bytes)
    g = plan_grid(params, x, y, phi, vel, None, wrench, devices, serial_tol, parallel_tol, margin)
    dtype = g.x.dtype
    if length is not None and not (_is_real(length) and np.isfinite(length) and length > 0):
        raise ValueError(f"length: expected a finite length > 0 [m] or None, got {length!r}")
    extra = (
        _limit("force_limit", force_limit, dtype, ((), (3,))),
        _nonneg("payload_mass", payload_mass, dtype, "kg"),
        _check_vector("payload_com", payload_com, dtype, (2,)),
        _nonneg("payload_inertia", payload_inertia, dtype, "kg m^2"),
        None if length is None else np.asarray(length, dtype),
    )
    guard = _output_guard("acceleration_map()", g, max_output_bytes)
    cap, diag = _lay_out(_evaluate(g, "acceleration", extra, chunk_size, progress, 4, guard), g)
    return AccelerationMap(*_axes(g), jnp.all(diag.reachable, axis=-1), *cap[:8], diag)


# -- stiffness ----------------------------------------------------------------------------------


class StiffnessMap(NamedTuple):
    """:func:`stiffness_map`: per pose of ``meshgrid(x, y, phi, indexing="ij")`` (``(..., nx, ny,
    nphi)``), from the stiffness ``matrix`` (..., 3, 3) ``K`` (at the balance under the map's
    wrench, unloaded without one): ``translational`` [N/m], the smallest eigenvalue of the inverse
    of the compliance's translational block (``C = K^-1``), the stiffness in the softest direction
    ``softest_direction`` (..., 2) (unit, ``x >= 0``) with the rotation free; ``rotational`` [N m/rad],
    ``1 / C_phiphi``; ``displacement`` (..., 3) ``X - X0`` under the wrench (None without one).
    NaN at flagged poses (``diagnostics.flags``, with :data:`~prr3jax.FLAG_NO_EQUILIBRIUM` and
    :data:`~prr3jax.FLAG_UNSTABLE`)."""

    x: jax.Array
    y: jax.Array
    phi: jax.Array
    reachable: jax.Array
    translational: jax.Array
    rotational: jax.Array
    softest_direction: jax.Array
    matrix: jax.Array
    displacement: jax.Array | None
    diagnostics: Diagnostics
    tolerances: jax.Array | None = None

    def usable(self) -> np.ndarray:
        """As :meth:`LoadMap.usable`: by the geometry (reach and margins); a pose whose balance
        fails under the wrench is NaN but does not cut the region."""
        loaded = FLAG_OVERFLOW | FLAG_NO_EQUILIBRIUM | FLAG_UNSTABLE
        return np.asarray(jnp.all(self.diagnostics.flags & ~loaded == 0, axis=-1))

    def usable_region(self, home=HOME) -> np.ndarray:
        """As :meth:`LoadMap.usable_region`."""
        return usable_region(self.usable(), self.x, self.y, home)


def _stiffness(params, pose, vel, extra, wrench, tols, loaded=True):
    out, diag = deflection_with_diagnostics(
        params, pose, wrench, extra, serial_tol=tols[0], parallel_tol=tols[1], loaded=loaded
    )
    translational, direction, rotational = softest(out.stiffness)
    return (translational, rotational, direction, out.stiffness, out.displacement), diag


_KERNELS.update(stiffness=_stiffness, unloaded_stiffness=functools.partial(_stiffness, loaded=False))


def stiffness_map(
    params: RobotParams,
    x,
    y,
    phi,
    stiffness: Stiffness,
    wrench=None,
    *,
    margin: float = MARGIN,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool | None = None,
    serial_tol: float | None = None,
    parallel_tol: float | None = None,
    max_output_bytes: int = MAX_OUTPUT_BYTES,
) -> StiffnessMap:
    """The stiffness of the springs ``stiffness`` (:class:`~prr3jax.Stiffness`, scalars or ``(3,)``
    per leg) at every pose of the grid of :func:`load_map` (docs/conventions.md, Stiffness):
    unloaded, or at the balance under ``wrench`` ``(3,)`` = (Fx, Fy, Mz about G) with the deflection
    there. Chunked, on ``devices`` and split over processes like :func:`load_map`; ``margin``,
    ``serial_tol``, ``parallel_tol`` as there. Not differentiable (host chunks); differentiate
    :func:`~prr3jax.stiffness_matrix` or :func:`~prr3jax.deflection` at the poses that matter."""
    max_output_bytes = _check_output_bytes(max_output_bytes)
    g = plan_grid(params, x, y, phi, None, None, wrench, devices, serial_tol, parallel_tol, margin)
    k = check_stiffness(stiffness)
    for name in Stiffness._fields:
        if getattr(k, name).shape != (3,):
            raise ValueError(
                f"stiffness.{name}: expected a scalar or shape (3,) for a map, got {getattr(k, name).shape}"
            )
    k = Stiffness(*(np.asarray(v, g.x.dtype) for v in k))
    guard = _output_guard("stiffness_map()", g, max_output_bytes)
    kind = "unloaded_stiffness" if wrench is None else "stiffness"
    fields, diag = _lay_out(_evaluate(g, kind, k, chunk_size, progress, 4, guard), g)
    translational, rotational, direction, matrix, displacement = fields
    return StiffnessMap(
        *_axes(g),
        jnp.all(diag.reachable, axis=-1),
        translational,
        rotational,
        direction,
        matrix,
        None if wrench is None else displacement,
        diag,
        jnp.asarray(g.tols),
    )
