"""The shimmy model's random-road response in exact form, on the general tools of
:mod:`memjax.studies.spectral`.

- :func:`iso8608_filter`, :func:`road_filter_for`: the road of eq 80 as an exact shaping
  filter.
- :func:`shimmy_state_space`, :func:`shimmy_road_state_space`, :func:`shimmy_rms`,
  :func:`stroke_rms`: the shimmy model on that road; :func:`spectral_ride_objective`: a sizing
  objective on the exact RMS for :func:`memjax.studies.size_meminerter`.
- :func:`exact_table5`, :func:`parallel_damper_scan`, :func:`gap_split`, :func:`fit_table5`:
  the paper's Table 5 in exact linear form, and a fit of its unstated values;
  :func:`spectral_report`: all of ``memjax spectral`` as files.
"""

from ._design import CONDITIONS as CONDITIONS
from ._design import PEAK_FACTOR as PEAK_FACTOR
from ._design import spectral_ride_objective as spectral_ride_objective
from ._report import spectral_report as spectral_report
from ._report import table5_markdown as table5_markdown
from ._road import ROAD_INPUTS as ROAD_INPUTS
from ._road import iso8608_filter as iso8608_filter
from ._road import road_filter_for as road_filter_for
from ._shimmy import OUTPUT_SETS as OUTPUT_SETS
from ._shimmy import RoadInput as RoadInput
from ._shimmy import shimmy_initial_state as shimmy_initial_state
from ._shimmy import shimmy_rms as shimmy_rms
from ._shimmy import shimmy_road_state_space as shimmy_road_state_space
from ._shimmy import shimmy_state_space as shimmy_state_space
from ._shimmy import stroke_rms as stroke_rms
from ._table5 import FIT_START as FIT_START
from ._table5 import exact_table5 as exact_table5
from ._table5 import fit_table5 as fit_table5
from ._table5 import gap_split as gap_split
from ._table5 import parallel_damper_scan as parallel_damper_scan
