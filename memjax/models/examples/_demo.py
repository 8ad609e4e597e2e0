"""``memjax demo``: the Figure 4 system by both methods, and how far apart they are."""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ...engine import simulate
from ._figure4 import FIGURE4, FIGURE4_CLASSICAL, figure4_args


def figure4_demo(out: str | None = None, *, mass: float = 10.0, k: float = 1000.0,
                 c: float = 5.0, v0: float = 0.12, t1: float = 5.0) -> dict:
    """Free response from ``x = 0, ẋ = v0`` by both methods (Table 1 device); prints and
    returns the relative differences, and with `out` writes ``figure4_demo.png`` there."""
    args = figure4_args(None, mass, k, c)
    ts = jnp.linspace(0.0, t1, 1001)
    runs = {}
    for name, system in (("integrated", FIGURE4), ("classical", FIGURE4_CLASSICAL)):
        sol = simulate(system, system.initial_state([0.0], [v0]), args, t1=t1, ts=ts,
                       rtol=1e-10, atol=1e-12)
        runs[name] = sol
        print(f"{name:>10}: status={sol.message()}, steps={int(sol.num_steps)}, "
              f"peak stroke={float(jnp.max(sol.state.x)):.5f} m")
    xi = np.asarray(runs["integrated"].state.x[:, 0])
    xc = np.asarray(runs["classical"].state.x[:, 0])
    ai = np.asarray(runs["integrated"].accelerations[:, 0])
    ac = np.asarray(runs["classical"].accelerations[:, 0])
    report = {
        "max |x_classical - x_integrated| / max |x_integrated|":
            float(np.max(np.abs(xc - xi)) / np.max(np.abs(xi))),
        "PTP x relative error": float(abs(np.ptp(xc) - np.ptp(xi)) / np.ptp(xi)),
        "PTP acceleration relative error": float(abs(np.ptp(ac) - np.ptp(ai)) / np.ptp(ai)),
    }
    for key, value in report.items():
        print(f"{key}: {value:.4%}")
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        Path(out).mkdir(parents=True, exist_ok=True)
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(ts, xi, label="integrated Lagrangian (eq 43)")
        ax.plot(ts, xc, "--", label="classical Lagrangian (eq 26)")
        ax.set(xlabel="t [s]", ylabel="x [m]", title="Figure 4 system: free response")
        ax.legend()
        fig.tight_layout()
        fig.savefig(Path(out) / "figure4_demo.png", dpi=120)
        plt.close(fig)
    return report
