"""The studies' progress: tqdm's bar (the notebook bar where Jupyter can draw it, its text bar
elsewhere) over countable steps, and :class:`Phases` for studies made of a few long calls.

``tqdm.auto`` picks the notebook bar inside any Jupyter kernel and, without ``ipywidgets``
installed (memjax does not require it), warns on every bar ("IProgress not found") with the path
of the user's tqdm installation, then draws nothing useful. This picks the notebook bar only
where ``ipywidgets`` can be imported, and the text bar (which a notebook shows as text) otherwise.
"""

from __future__ import annotations

import contextlib
import importlib.util
import sys
import time

if importlib.util.find_spec("ipywidgets") is not None:
    from tqdm.auto import tqdm as tqdm
else:
    from tqdm.std import tqdm as tqdm

__all__ = ["Phases", "tqdm"]


class Phases:
    """The phases of a long study, announced on stderr as they start and end.

    A phase that is one compiled call (an eigenvalue map, a batch of long simulations) has no
    countable steps, so no rate and no estimate of its end that could be trusted; each line says
    which phase of how many is running and, when it ends, how long it took::

        memjax stability [2/6] stability map, speed x load (64 x 64) ... N.N s (total N.N s)

    Use as ``phases = Phases("memjax stability", 6, enabled)`` and ``with phases("name"): ...``.
    A phase that raises ends its line with ``failed after N.N s`` before the error propagates.
    """

    def __init__(self, name: str, total: int, enabled: bool = True, stream=None):
        self.name, self.total, self.enabled = name, total, enabled
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self.start = time.perf_counter()

    @contextlib.contextmanager
    def __call__(self, phase: str):
        self.done += 1
        begin = time.perf_counter()
        if self.enabled:
            print(f"{self.name} [{self.done}/{self.total}] {phase} ...", end=" ",
                  file=self.stream, flush=True)
        try:
            yield
        except BaseException:
            if self.enabled:
                print(f"failed after {time.perf_counter() - begin:.1f} s", file=self.stream,
                      flush=True)
            raise
        if self.enabled:
            now = time.perf_counter()
            print(f"{now - begin:.1f} s (total {now - self.start:.1f} s)", file=self.stream,
                  flush=True)
