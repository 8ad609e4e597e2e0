"""The reproduction of the paper's Section 6.3 with the shimmy model: Tables 4-5 beside the
paper's values, Figs 8 and 10, the trend claims (Figs 9, 11-13) and the calibration of the
unstated pulse parameters to Table 4 (``memjax reproduce``, ``memjax calibrate``)."""

from ._calibrate import calibrate as calibrate
from ._calibrate import make_loss as make_loss
from ._calibrate import to_physical as to_physical
from ._calibrate import to_unconstrained as to_unconstrained
from ._reproduce import LOADS as LOADS
from ._reproduce import TREND_CLAIMS as TREND_CLAIMS
from ._reproduce import CaseResult as CaseResult
from ._reproduce import pulse_cases as pulse_cases
from ._reproduce import random_cases as random_cases
from ._reproduce import reproduce as reproduce
from ._reproduce import run_cases as run_cases
from ._reproduce import table_rows as table_rows
from ._reproduce import trend_verdicts as trend_verdicts
