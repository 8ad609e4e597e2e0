"""Mechanical memory elements (paper Section 2) and their memory state functions (Section 5.1)."""

from ._memdamper import AbstractMemDamper as AbstractMemDamper
from ._memdamper import LinearDamper as LinearDamper
from ._memdamper import TaperedMemDamper as TaperedMemDamper
from ._meminerter import AbstractMemInerter as AbstractMemInerter
from ._meminerter import FluidMemInerter as FluidMemInerter
from ._meminerter import LinearMemInerter as LinearMemInerter
from ._meminerter import PolynomialMemInerter as PolynomialMemInerter
from ._memspring import AbstractMemSpring as AbstractMemSpring
from ._memspring import CubicMemSpring as CubicMemSpring
from ._memspring import LinearSpring as LinearSpring
