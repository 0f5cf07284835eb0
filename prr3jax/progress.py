"""Progress bars for long sweeps and optimisation loops (tqdm; quiet when disabled)."""

from __future__ import annotations

from collections.abc import Iterable

from tqdm.auto import tqdm

__all__ = ["progress"]


def progress(iterable: Iterable, *, total: int | None = None, desc: str = "", enable: bool | None = None):
    """Wrap ``iterable`` in a progress bar on stderr.

    ``enable=None`` shows the bar only for more than one step; ``False`` never shows it.
    """
    if enable is None:
        enable = total is None or total > 1
    return tqdm(iterable, total=total, desc=desc, disable=not enable, leave=False, dynamic_ncols=True)
