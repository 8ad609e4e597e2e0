"""Models built on the engine and the elements, written as a user writes a model:
:mod:`memjax.models.examples` (the paper's Figure 4 system), :mod:`memjax.models.shimmy`
(the 9-DOF vehicle shimmy system of Section 6), :mod:`memjax.models.fractional` (both with a
fractional-order damper, paper Sections 2, 3 and 5) and :mod:`memjax.models.rig` (a test rig
of a memory device, for identification). Their sweep members are :class:`SweepMember` values:
the run, its batched form, the units of its outputs and its status legend as declared
fields."""

from ._member import SweepMember as SweepMember
