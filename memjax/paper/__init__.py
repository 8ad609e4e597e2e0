"""The paper's studies of its 9-DOF vehicle shimmy model (Section 6), built on the general
study tools of :mod:`memjax.studies`:

- :mod:`memjax.paper.reproduction`: Tables 4-5 beside the paper's values, Figs 8 and 10, the
  trend claims, the calibration of the unstated pulse parameters (``memjax reproduce``,
  ``memjax calibrate``);
- :mod:`memjax.paper.stability`: the shimmy model's modes over speed and load, its critical
  speed and limit cycles, and the parallel-damper variant fitted to Table 5
  (``memjax stability``);
- :mod:`memjax.paper.spectral`: the road of eq 80 as a shaping filter, the exact linear
  Table 5 and its fit, and the spectral sizing objective (``memjax spectral``).

Import the sub-packages by name (``from memjax.paper import reproduction``); ``import memjax``
loads none of them.
"""
