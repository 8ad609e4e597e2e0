"""Mechanical memory elements (paper Section 2) and their memory state functions (Section 5.1)."""

from ._caputo import CaputoKernel as CaputoKernel
from ._caputo import caputo_l1 as caputo_l1
from ._caputo import graded_mesh as graded_mesh
from ._caputo import kernel_relaxation as kernel_relaxation
from ._caputo import l1_relaxation as l1_relaxation
from ._fast_l1 import caputo_l1_fast as caputo_l1_fast
from ._fast_l1 import l1_fast_relaxation as l1_fast_relaxation
from ._fractional import AbstractFractionalElement as AbstractFractionalElement
from ._fractional import FractionalMemDamper as FractionalMemDamper
from ._fractional import FractionalMemSpring as FractionalMemSpring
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
