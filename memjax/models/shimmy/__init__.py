"""The vehicle shimmy model with mem-inerters of paper Section 6, written as a memjax user
would: on the public API of the engine and the elements only.

Parameters (:class:`ShimmyParams`, Tables 1-3), tire (:class:`MagicFormula`, eqs 74-77), roads
(:class:`PulseRoad`, eq 79; :func:`random_road`, eq 80), the model by both methods
(:func:`integrated_system`, :func:`classical_system`, :func:`simulate_shimmy`), the evaluation
indicators of Section 6.3 and the paper's Tables 4-5 (:data:`TABLE4`, :data:`TABLE5`), the
random-road runs reduced to them (:func:`shimmy_member`, :func:`shimmy_batch`) and the
ride-comfort objective of a mem-inerter sizing (:func:`ride_objective`).
"""

from ._design import ride_objective as ride_objective
from ._indicators import INDICATOR_UNITS as INDICATOR_UNITS
from ._indicators import INDICATORS as INDICATORS
from ._indicators import compare as compare
from ._indicators import indicator_signals as indicator_signals
from ._indicators import indicator_values as indicator_values
from ._indicators import liftoff_fraction as liftoff_fraction
from ._indicators import lowest_stroke as lowest_stroke
from ._indicators import peak_stroke as peak_stroke
from ._indicators import relative_error as relative_error
from ._indicators import time_series as time_series
from ._model import COORDINATES as COORDINATES
from ._model import MASS_PATTERN as MASS_PATTERN
from ._model import ROAD_SUBSTEPS as ROAD_SUBSTEPS
from ._model import STROKE_CONSTRAINTS as STROKE_CONSTRAINTS
from ._model import classical_system as classical_system
from ._model import initial_state as initial_state
from ._model import integrated_system as integrated_system
from ._model import lateral_forces as lateral_forces
from ._model import simulate_shimmy as simulate_shimmy
from ._model import spring_deflections as spring_deflections
from ._model import strokes as strokes
from ._model import system_for as system_for
from ._model import tire_loads as tire_loads
from ._paper import TABLE4 as TABLE4
from ._paper import TABLE5 as TABLE5
from ._paper import TABLE5_CASES as TABLE5_CASES
from ._paper import printed_error_range as printed_error_range
from ._params import LOAD_FRACTION as LOAD_FRACTION
from ._params import SPRUNG_MASS as SPRUNG_MASS
from ._params import ShimmyParams as ShimmyParams
from ._road import ISO8608_GQ as ISO8608_GQ
from ._road import AbstractRoad as AbstractRoad
from ._road import PulseRoad as PulseRoad
from ._road import RandomRoad as RandomRoad
from ._road import iso8608_psd as iso8608_psd
from ._road import pulse_road as pulse_road
from ._road import random_road as random_road
from ._road import road_class_gq as road_class_gq
from ._road import stationary_variance as stationary_variance
from ._sweep import MEMBER_PARAMETERS as MEMBER_PARAMETERS
from ._sweep import SWEEP_STROKE_LIMIT as SWEEP_STROKE_LIMIT
from ._sweep import member_conditions as member_conditions
from ._sweep import shimmy_batch as shimmy_batch
from ._sweep import shimmy_member as shimmy_member
from ._tire import MagicFormula as MagicFormula
from ._tire import smooth_positive_part as smooth_positive_part
from ._tire import static_front_load as static_front_load
from ._tire import vertical_loads as vertical_loads
