"""Accuracy of identification from synthetic rig histories (memjax.studies.identification).

    python benchmarks/identification.py     # writes benchmarks/identification.json

One process, float64, CPU. Three parts, each a function of the package: the recovery table
(``recovery_table()``: the fluid and tanh laws by the spline and the fluid geometry (r_h, w) at
noise 0, 1 and 5 %, one realisation each, key 0), the coverage of the 95 % Gauss-Newton
intervals of (r_h, w) over 50 noise realisations (``coverage(..., key 7)``) at 1 and 5 %, and
Table 4's pulse indicators with the fluid law learned at 1 % noise (key 0) in place of the
Table 1 device, against the device itself (``pulse_cases``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform

import jax
import numpy as np

import memjax
from memjax.elements import FluidMemInerter
from memjax.models.rig import measure
from memjax.paper.reproduction import pulse_cases
from memjax.studies import identification as idf


def _plain(row):
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in row.items()
            if k != "learned"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__),
                                                      "identification.json"))
    args = parser.parse_args(argv)
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                       "memjax": memjax.__version__, "jax": jax.__version__}}
    out["table"] = [_plain(r) for r in idf.recovery_table()]
    programme = idf.Programme(idf.TRAINING_RECORDS)
    out["coverage"] = {}
    for noise in (0.01, 0.05):
        c = idf.coverage(programme, FluidMemInerter(), noise, 50, jax.random.key(7),
                         start=idf.GEOMETRY_START)
        out["coverage"][str(noise)] = {"names": list(idf.IDENTIFIABLE),
                                       "covered": c["covered"].tolist(),
                                       "converged": c["converged"], "realisations": 50}
    true, knots = idf.LAWS["fluid"]
    clean = programme.simulate(true)
    learned, _ = idf.fit_law(programme, measure(clean, 0.01, jax.random.key(0)), knots)
    truth, fitted = pulse_cases(keep_series=()), pulse_cases(keep_series=(), meminerter=learned)
    errors = {f"{load}/{m}/{k}": abs(getattr(fitted[load], m)[k] - getattr(truth[load], m)[k])
              / abs(getattr(truth[load], m)[k])
              for load in truth for m in ("integrated", "classical")
              for k in truth[load].integrated}
    out["table4"] = {"relative_errors": errors, "worst": max(errors.values()),
                     "all_ok": all(fitted[load].ok for load in fitted)}
    J = idf.geometry_jacobian(programme, clean)
    values, vectors, cond = idf.hessian_spectrum(J)
    out["spectrum"] = {"names": list(idf.ASKED), "eigenvalues": values.tolist(),
                       "eigenvectors": vectors.tolist(), "condition": float(cond)}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1, default=lambda o: np.asarray(o).tolist())
    print(json.dumps({"worst_table4": out["table4"]["worst"], "coverage": out["coverage"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
