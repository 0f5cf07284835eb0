"""The usable workspace: the connected part of a grid's usable poses that holds the home pose.

A map's usable poses (every leg reachable, every ``|u.e|`` and the parallel margin above the
margin; docs/conventions.md, Usable poses) may form several islands, and the loads grow without
bound towards the singular curves between them: a robot started at its home pose can only reach
the island it starts in without crossing a singularity. :func:`usable_region` keeps, for each
orientation of the grid separately, the connected component (4-connectivity on the ``(x, y)``
grid: a point's neighbours are the points one step along ``x`` or along ``y``, not the diagonal
ones) that contains the grid point nearest the home position ``home`` (default the centre of the
base, ``(0, 0)``). Where that point is itself not usable the region is empty.

The labelling is ``scipy.ndimage.label`` on the host (linear time in the number of points).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HOME", "FOUR_CONNECTED", "home_index", "usable_region"]

#: Default home position (x, y) of the usable region [m]: the centre of the base.
HOME = (0.0, 0.0)
#: The neighbourhood of the labelling: 4-connectivity (no diagonal neighbours).
FOUR_CONNECTED = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def home_index(x, y, home=HOME) -> tuple[int, int]:
    """Index ``(i, j)`` of the grid point of ``meshgrid(x, y, indexing="ij")`` nearest ``home``
    (each axis separately; ties go to the lower index)."""
    home = np.asarray(home, dtype=float)
    if home.shape != (2,) or not np.all(np.isfinite(home)):
        raise ValueError(f"home: expected a finite position (x, y) in m, got {np.asarray(home).tolist()}")
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return int(np.argmin(np.abs(x - home[0]))), int(np.argmin(np.abs(y - home[1])))


def usable_region(usable, x, y, home=HOME) -> np.ndarray:
    """The usable region of a grid, per orientation.

    ``usable`` is a boolean array ``(..., nx, ny, nphi)`` on ``meshgrid(x, y, phi,
    indexing="ij")`` (leading axes: designs); the result, of the same shape, is True on the
    4-connected component of each ``usable[..., :, :, k]`` that contains the grid point nearest
    ``home`` (:func:`home_index`), False elsewhere (everywhere, where that point is not usable).
    """
    usable = np.asarray(usable, dtype=bool)
    if usable.ndim < 3:
        raise ValueError(f"usable: expected a boolean grid (..., nx, ny, nphi), got shape {usable.shape}")
    nx, ny = usable.shape[-3:-1]
    if (np.size(x), np.size(y)) != (nx, ny):
        raise ValueError(f"x, y: {np.size(x)} x {np.size(y)} points for a grid of {nx} x {ny}")
    from scipy import ndimage  # here, not at import: it adds about 0.3 s to every `import prr3jax`

    i, j = home_index(x, y, home)
    out = np.zeros_like(usable)
    for lead in np.ndindex(usable.shape[:-3]):
        for k in range(usable.shape[-1]):
            plane = usable[lead + (slice(None), slice(None), k)]
            if not plane[i, j]:
                continue
            labels, _ = ndimage.label(plane, structure=FOUR_CONNECTED)
            out[lead + (slice(None), slice(None), k)] = labels == labels[i, j]
    return out
