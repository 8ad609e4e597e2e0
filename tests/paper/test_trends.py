"""The paper's claims about the two methods (Section 6.3), claim by claim, on simulated values.

Each test asserts the inequality the paper states, on this model with its documented default
parameters, for the claims that this model reproduces. The claims it does not reproduce are
listed, with the measured numbers and the reasons, in docs/reproduction.md ("Claim by claim");
they are named in the docstrings below so that the two lists stay together.

Shared runs are computed once per module: the three pulse load cases (Table 4) and the random
cases of Table 5 plus the half load of Fig 13, for :data:`SEEDS` road seeds. Random-road RMS
errors scatter from road to road (10 s runs, docs/paper.md §5), so the random claims are asserted on
the median over the seeds, not on one road. Everything here is slow (about 1 min for the
pulse runs, 2-3 min for the random ones on 2 CPU cores).
"""

import math

import numpy as np
import pytest

from memjax.models.shimmy import INDICATORS, TABLE5
from memjax.paper.reproduction import pulse_cases, random_cases_by_seed

pytestmark = pytest.mark.slow

#: Road seeds of the random-road claims (all the seeds measured for the report).
SEEDS = tuple(range(8))
#: "Of the paper's order": within half a decade (a factor √10) of the paper's error.
HALF_DECADE = math.sqrt(10.0)
LOAD_ORDER = ("none", "half", "full")


@pytest.fixture(scope="module")
def pulse():
    """Table 4 at the defaults: ``{load: CaseResult}``."""
    return pulse_cases(keep_series=())


@pytest.fixture(scope="module")
def random_errors():
    """Median over :data:`SEEDS` of the relative error, ``{case: {indicator: float}}``, and the
    per-seed results."""
    by_seed = random_cases_by_seed(SEEDS)
    runs = [by_seed[seed] for seed in SEEDS]
    median = {case: {k: float(np.median([r[case].error[k] for r in runs])) for k in INDICATORS}
              for case in runs[0]}
    return median, runs


def test_a_pulse_methods_differ(pulse):
    """Claim (a), pulse, qualitative part only: the classical method's PTP values of the
    suspension indicators differ from the integrated method's, far above the solver tolerance
    (rtol 1e-8).

    Not reproduced: the size. Table 4's errors are 6-25 %; here they are at most 1.2 % at the
    default pulse length of 5 m (and at most 5 % at the calibrated values), and the shimmy
    angles θ1-θ3 agree to < 1e-4 (they are set by the initial disturbance and barely feel the
    suspension). See docs/reproduction.md.
    """
    for load, r in pulse.items():
        assert r.ok, (load, r.message)
        for k in ("BA", "SWS_L", "SWS_R", "DTL_L", "DTL_R", "BRAA"):
            assert r.error[k] > 3e-4, (load, k, r.error[k])
        assert max(r.error.values()) < 0.05  # the measured size, far below the paper's


def test_a_random_errors_of_paper_order(random_errors):
    """Claim (a), random road: the errors of BA (cases 2-4), DTL_R and BRAA (all four cases)
    and DTL_L (cases 1-3) are within half a decade of Table 5's (medians; in cases 2-4 most
    runs stop when a stroke leaves the mem-inerter's domain, and their errors are over the
    valid windows before the stop).

    Not reproduced: SWS at low excitation (cases 1-2, errors 2.5-4.1 % vs 9-13 %), BA on the
    class A road (1.2 % vs 10.4 %), θ1-θ3 except in case 3 (0.1-1.8 % vs 7-14 %) and, since
    the domain is checked on both sides, DTL_L in case 4 (1.57 % vs 5.56 %, over windows of
    2-7.5 s: no case-4 run reaches 10 s).
    """
    median, _ = random_errors
    checks = [("BA", c) for c in ("2", "3", "4")] + [
        (k, c) for k in ("DTL_R", "BRAA") for c in ("1", "2", "3", "4")] + [
        ("DTL_L", c) for c in ("1", "2", "3")]
    for k, case in checks:
        ours, paper = median[case][k], TABLE5[int(case)][k][2]
        assert paper / HALF_DECADE < ours < paper * HALF_DECADE, (case, k, ours, paper)


def test_b_pulse_load_trend_sws_braa(pulse):
    """Claim (b), Fig 9 / Table 4, the part reproduced at the default parameters: with
    increasing load the PTP errors of SWS_L, SWS_R and BRAA increase.

    Not reproduced: BA (0.89 → 0.24 → 0.49 %) does not increase and DTL (0.32 → 0.34 → 0.27 %,
    0.29 → 0.17 → 0.22 %) does not decrease; θ1-θ3 errors are < 1e-4 (no trend to speak of).
    Even the reproduced part depends on the unstated pulse length: at l = 2-3 m the SWS errors
    decrease with load (docs/reproduction.md).
    """
    for k in ("SWS_L", "SWS_R", "BRAA"):
        errors = [pulse[load].error[k] for load in LOAD_ORDER]
        assert errors[0] < errors[1] < errors[2], (k, errors)


def test_c_rms_errors_increase_with_roughness(random_errors):
    """Claim (c), Fig 11, cases (1) → (3): at 30 m/s, no load, class A → class B increases the
    RMS error of every indicator (median over the seeds; per seed it holds in 5-8 of 8, DTL_L
    being the least robust; case 3's runs mostly stop at the domain's lower end, so its errors
    are over 3.6-10 s windows)."""
    median, _ = random_errors
    for k in INDICATORS:
        assert median["3"][k] > median["1"][k], (k, median["1"][k], median["3"][k])


def test_d_rms_errors_increase_with_speed(random_errors):
    """Claim (d), Fig 12, cases (2) → (3): on class B, no load, 20 → 30 m/s increases the RMS
    errors of BA, SWS_R, DTL_R, θ1-θ3 and BRAA (median over the seeds; per seed 4-8 of 8).

    Not reproduced since the domain is checked on both sides: SWS_L (4.14 → 4.01 %) and DTL_L
    (5.58 → 5.38 %). Most runs of both cases now stop when the classical stroke reaches −w/2
    (7 of 8 roads each), so the two cases are compared over valid windows of different
    lengths (6.2-10 s and 3.6-10 s), and the per-seed verdicts are weak (SWS_L 3 of 8, BRAA 4).
    """
    median, _ = random_errors
    for k in ("BA", "SWS_R", "DTL_R", "theta1", "theta2", "theta3", "BRAA"):
        assert median["3"][k] > median["2"][k], (k, median["2"][k], median["3"][k])


def test_e_theta_errors_fall_with_load(random_errors):
    """Claim (e), Fig 13, cases (3) → (3h) → (4), the part reproduced: under random excitation
    the RMS errors of θ1 and θ3 are lower at full load than at no load (per seed 7 of 8), and
    that of θ2 rises and then falls (median 6.22 → 6.44 → 1.63 %; 4 of 8 roads).

    Restated since the domain is checked on both sides: the paper's θ1 and θ3 errors decrease
    through the half load, ours rise first (θ1 6.36 → 6.63 → 1.75 %, θ3 6.21 → 6.50 →
    1.68 %), so only the no-load to full-load fall is asserted. Not reproduced: the errors of
    BA, SWS, DTL and BRAA do not increase with the load. The half- and full-load runs almost
    all stop when a stroke leaves the domain (complete on 1 and 0 of 8 roads; windows down to
    2 s), so these medians compare windows of different lengths (docs/reproduction.md).
    """
    median, _ = random_errors
    for k in ("theta1", "theta3"):
        errors = [median[c][k] for c in ("3", "3h", "4")]
        assert errors[0] > errors[2], (k, errors)
    theta2 = [median[c]["theta2"] for c in ("3", "3h", "4")]
    assert theta2[1] > theta2[0] and theta2[1] > theta2[2], theta2
