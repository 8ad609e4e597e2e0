"""The studies' progress bar: tqdm's notebook bar where Jupyter can draw it, its text bar elsewhere.

``tqdm.auto`` picks the notebook bar inside any Jupyter kernel and, without ``ipywidgets``
installed (memjax does not require it), warns on every bar ("IProgress not found") with the path
of the user's tqdm installation, then draws nothing useful. This picks the notebook bar only
where ``ipywidgets`` can be imported, and the text bar (which a notebook shows as text) otherwise.
"""

from __future__ import annotations

import importlib.util

if importlib.util.find_spec("ipywidgets") is not None:
    from tqdm.auto import tqdm as tqdm
else:
    from tqdm.std import tqdm as tqdm

__all__ = ["tqdm"]
