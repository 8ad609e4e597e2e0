"""The reproduction of the paper's Section 6.3 with the shimmy model: Tables 4-5 beside the
paper's values, Figs 8 and 10, the trend claims (Figs 9, 11-13) and the calibration of the
unstated pulse parameters to Table 4 (``memjax reproduce``, ``memjax calibrate``).

Running the cases (:mod:`._cases`), reporting them (:mod:`._report`) and judging the trend
claims (:mod:`._trends`) are separate; :func:`reproduce` and :func:`calibrate` put them together.
"""

from ._calibrate import calibrate as calibrate
from ._calibrate import make_loss as make_loss
from ._calibrate import to_physical as to_physical
from ._calibrate import to_unconstrained as to_unconstrained
from ._cases import LOADS as LOADS
from ._cases import RANDOM_CASES as RANDOM_CASES
from ._cases import STOP_MARGIN as STOP_MARGIN
from ._cases import CaseResult as CaseResult
from ._cases import pulse_cases as pulse_cases
from ._cases import random_cases as random_cases
from ._cases import random_cases_by_seed as random_cases_by_seed
from ._cases import run_cases as run_cases
from ._cases import run_method as run_method
from ._cases import stack_cases as stack_cases
from ._report import table_rows as table_rows
from ._reproduce import reproduce as reproduce
from ._trends import TREND_CLAIMS as TREND_CLAIMS
from ._trends import trend_verdicts as trend_verdicts
