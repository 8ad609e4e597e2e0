"""Identification: a device's geometry and a memory element's law from rig histories, by least
squares through memjax's simulation of the integrated Lagrangian.

- :class:`Programme` and :class:`Record`: the rig records of a test (:data:`TRAINING_RECORDS`,
  :data:`VALIDATION_RECORDS`), simulated by ``Programme.simulate``.
- :func:`fit_geometry`: the fluid mem-inerter's geometry (log parameters), with Gauss-Newton
  :func:`intervals`; :func:`geometry_jacobian` and :func:`hessian_spectrum` say which
  parameters the data determine.
- :func:`fit_law`: a free-form law, a :class:`~memjax.elements.SplineMemInerter`.
- :func:`law_errors`, :func:`prediction_errors`: how far a learned law is from the truth;
  :func:`recovery_table` the errors at several noise levels, :func:`coverage` the intervals'
  coverage over noise realisations.
"""

from ._errors import law_errors as law_errors
from ._errors import prediction_errors as prediction_errors
from ._fit import FitResult as FitResult
from ._fit import hessian_spectrum as hessian_spectrum
from ._fit import least_squares as least_squares
from ._geometry import ASKED as ASKED
from ._geometry import IDENTIFIABLE as IDENTIFIABLE
from ._geometry import Z95 as Z95
from ._geometry import coverage as coverage
from ._geometry import fit_geometry as fit_geometry
from ._geometry import geometry_device as geometry_device
from ._geometry import geometry_jacobian as geometry_jacobian
from ._geometry import intervals as intervals
from ._law import SMOOTHNESS as SMOOTHNESS
from ._law import START_INERTANCE as START_INERTANCE
from ._law import fit_law as fit_law
from ._programme import TRAINING_RECORDS as TRAINING_RECORDS
from ._programme import VALIDATION_RECORDS as VALIDATION_RECORDS
from ._programme import Programme as Programme
from ._programme import Record as Record
from ._table import GEOMETRY_START as GEOMETRY_START
from ._table import LAWS as LAWS
from ._table import NOISE_LEVELS as NOISE_LEVELS
from ._table import recovery_table as recovery_table
