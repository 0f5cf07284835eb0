"""Progress bars for long sweeps and optimisation loops (tqdm; quiet when disabled)."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

# A notebook widget only where ipywidgets can draw one: without it, tqdm.auto warns ("IProgress not
# found") on every bar; plain tqdm writes a text bar to stderr instead.
if importlib.util.find_spec("ipywidgets") is not None:
    from tqdm.auto import tqdm
else:
    from tqdm import tqdm

__all__ = ["progress"]


def progress(iterable: Iterable, *, total: int | None = None, desc: str = "", enable: bool | None = None):
    """Wrap ``iterable`` in a progress bar on stderr.

    ``enable=None`` shows the bar only for more than one step; ``False`` never shows it.
    """
    if enable is None:
        enable = total is None or total > 1
    return tqdm(iterable, total=total, desc=desc, disable=not enable, leave=False, dynamic_ncols=True)
