"""How many members of a sweep failed, and why, in one line: what :func:`memjax.studies.run_sweep`
records as its Dataset's ``failures`` attribute and logs, and what ``memjax sweep`` prints."""

from __future__ import annotations

import numpy as np

#: The reason of a member that failed with status 0: a non-finite floating-point output.
NONFINITE_OUTPUT = "a non-finite output"


def _legend(text: str) -> dict[int, str]:
    """``{code: message}`` from a status legend ``"0: success; 1: ..."``."""
    out = {}
    for item in (text or "").split("; "):
        code, sep, message = item.partition(": ")
        if sep and code.strip().isdigit():
            out[int(code)] = message
    return out


def failure_summary(dataset) -> str:
    """One line: how many members of a :func:`~memjax.studies.run_sweep` result failed, by
    status, with the status legend's messages, e.g. ``"50 of 144 members failed: 30 constraint
    violated: meminerter stroke left (status 5); 20 ... (status 6)"``, or ``"0 of 8 members
    failed"``. A member flagged ``failed`` with status 0 failed on a non-finite output.

    **Arguments:**

    - `dataset`: a Dataset returned by :func:`~memjax.studies.run_sweep` (or read back from
      its NetCDF file), with its ``status`` and ``failed`` variables.
    """
    if "status" not in dataset or "failed" not in dataset:
        raise ValueError("dataset: needs the 'status' and 'failed' variables of a run_sweep "
                         "result")
    status = np.asarray(dataset["status"].values).ravel()
    failed = np.asarray(dataset["failed"].values).ravel().astype(bool)
    n, k = status.size, int(failed.sum())
    if not k:
        return f"0 of {n} members failed"
    messages = _legend(dataset["status"].attrs.get("legend", ""))
    parts = []
    for code in np.unique(status[failed]):
        count = int(np.sum(failed & (status == code)))
        reason = (NONFINITE_OUTPUT if code == 0
                  else messages.get(int(code), "see the status legend"))
        parts.append(f"{count} {reason} (status {int(code)})")
    return f"{k} of {n} members failed: {'; '.join(parts)}"
