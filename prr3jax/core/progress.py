"""Progress bars for long sweeps and optimisation loops (tqdm; quiet when disabled)."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterable

# A notebook widget only where ipywidgets can draw one: without it, tqdm.auto warns ("IProgress not
# found") on every bar; plain tqdm writes a text bar to stderr instead.
if importlib.util.find_spec("ipywidgets") is not None:
    from tqdm.auto import tqdm
else:
    from tqdm import tqdm

__all__ = ["progress"]


def _terminal() -> bool:
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


def progress(iterable: Iterable, *, total: int | None = None, desc: str = "", enable: bool | None = None):
    """Wrap ``iterable`` in a progress bar on stderr.

    ``enable=None`` shows the bar only for more than one step; ``False`` never shows it. The bar
    counts a step when the loop body for it has finished, at most ``total`` (an iterable with one
    item more, such as a final evaluation after the last step, ends at ``total/total``). The
    first step, which usually compiles, is left out of the rate and the time estimate. In a
    terminal the bar is cleared at the end; in a log (CI, a file) its final line, at the true
    count, is kept, and written once: the step that reaches ``total`` is counted without a
    refresh, so that only the closing line shows 100 %.
    """
    if enable is None:
        enable = total is None or total > 1
    bar = tqdm(total=total, desc=desc, disable=not enable, leave=not _terminal(), dynamic_ncols=True)
    try:
        for k, item in enumerate(iterable):
            yield item
            if k == 0:
                bar.unpause()  # time the rate from the end of the first (compiling) step
            if total is not None and bar.n + 1 >= total:
                bar.n = total  # shown by close(): a refresh here would write a second 100 % line
            elif total is None or bar.n < total:
                bar.update()
    finally:
        bar.close()
