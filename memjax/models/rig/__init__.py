"""A test rig for memory devices, written as a memjax user would: the device between a
displacement-driven base and a mass (or a fixed base and a force-driven mass), as an
integrated Lagrangian, with its stroke and force histories and noisy measurements of them.
"""

from ._excitation import MultiSine as MultiSine
from ._laws import TanhMemInerter as TanhMemInerter
from ._measure import measure as measure
from ._rig import DISPLACEMENT_RIG as DISPLACEMENT_RIG
from ._rig import DOMAIN_CONSTRAINT as DOMAIN_CONSTRAINT
from ._rig import FORCE_RIG as FORCE_RIG
from ._rig import KINDS as KINDS
from ._rig import Rig as Rig
from ._rig import RigHistory as RigHistory
from ._rig import simulate_rig as simulate_rig
