"""Progress bars of the long offline commands, through tqdm and only on a terminal.

``scripts/reproduce_paper.py``, ``studies/robustness.py`` and
``studies/timing_study.py`` show how far a run has got. On a terminal that is
a tqdm bar on stderr; written to a file or a pipe (a log, CI) nothing of it
is written, so a log holds no carriage returns, only the lines the command
prints when a part is done.
"""

from __future__ import annotations

import sys
from typing import Callable, TextIO

from tqdm import tqdm

__all__ = ["bar", "step_reporter"]


def bar(total: int | None, desc: str, *, unit: str = "it", stream: TextIO | None = None,
        leave: bool = False) -> tqdm:
    """A tqdm bar on ``stream`` (default stderr), disabled unless ``stream`` is a terminal.

    Parameters
    ----------
    total : int or None
        Number of units of the whole job (None: unknown).
    desc : str
        Label in front of the bar.
    unit : str
        Name of one unit (``"step"``, ``"run"``, ``"bag"``).
    stream : file, optional
        Where the bar goes; default ``sys.stderr`` at the time of the call.
    leave : bool
        Keep the finished bar on the screen (default: erase it, the caller
        prints its own summary line).

    Returns
    -------
    tqdm
        Use as a context manager or call ``close()``; ``update(n)`` advances.
    """
    stream = sys.stderr if stream is None else stream
    on_terminal = bool(getattr(stream, "isatty", None) and stream.isatty())
    return tqdm(total=total, desc=desc, unit=unit, file=stream, leave=leave,
                disable=not on_terminal, dynamic_ncols=True)


def step_reporter(desc: str, *, unit: str = "step", stream: TextIO | None = None) -> Callable[[int, int], None]:
    """A ``progress(k, T)`` callback (as ``ftc_controller.core.offline.simulate`` calls it) over a :func:`bar`.

    The bar is made at the first call (when ``T`` is known) and closed once
    ``k >= T``.

    Parameters
    ----------
    desc, unit, stream
        As for :func:`bar`.

    Returns
    -------
    callable
        ``report(k, T)``: step ``k`` of ``T`` reached.
    """
    state: dict = {}

    def report(k: int, total: int) -> None:
        b = state.get("bar")
        if b is None:
            b = state["bar"] = bar(total, desc, unit=unit, stream=stream)
        if k > b.n:
            b.update(k - b.n)
        if k >= total:
            b.close()

    return report
