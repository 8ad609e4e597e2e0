"""Models built on the engine and the elements, written as a user writes a model:
:mod:`memjax.models.examples` (the paper's Figure 4 system) and :mod:`memjax.models.shimmy`
(the 9-DOF vehicle shimmy system of Section 6)."""
