"""A sweep member: a function of one member's parameters together with what a sweep needs to
know about it, as declared fields instead of attributes set on a function.

:func:`memjax.studies.run_sweep` takes any function ``fn(member) -> {name: value}``; a
:class:`SweepMember` adds its batched form (run for a whole chunk in lockstep), the units of
its outputs and the message of each status code, which the sweep writes into its Dataset (the
``units`` and the status ``legend`` attributes). As an ``equinox.Module`` it is a value: two
members with the same fields are equal, and a sweep store fingerprints it field by field.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import equinox as eqx


class SweepMember(eqx.Module):
    """A sweep member function and its declared sweep metadata.

    **Arguments:**

    - `run`: ``run(member, *args, **kwargs) -> {name: value}``, one member's run (a JAX
      function of the member's values); calling the :class:`SweepMember` calls it.
    - `batched`: ``batched(members, **kwargs)``, the same for a batch ``{name: (B,) array}``
      with a leading batch axis on every output, or ``None`` (then a sweep uses
      ``jax.vmap(run)``). A ``functools.partial`` of the member passes its keyword arguments
      to both.
    - `units`: ``{output: unit}``.
    - `status_messages`: the message of each status code, indexed by the code (as
      ``system.status_messages``).
    """

    run: Callable
    batched: Callable | None = None
    units: Mapping[str, str] = eqx.field(default_factory=dict)
    status_messages: tuple[str, ...] = ()

    def __check_init__(self):
        if not callable(self.run):
            raise ValueError(f"SweepMember: run must be callable (got {type(self.run).__name__})")
        if self.batched is not None and not callable(self.batched):
            raise ValueError(f"SweepMember: batched must be callable or None (got "
                             f"{type(self.batched).__name__})")
        if not (isinstance(self.units, Mapping) and all(
                isinstance(k, str) and isinstance(v, str) for k, v in self.units.items())):
            raise ValueError("SweepMember: units must be a mapping {output: unit} of strings")
        if not (isinstance(self.status_messages, tuple)
                and all(isinstance(m, str) for m in self.status_messages)):
            raise ValueError("SweepMember: status_messages must be a tuple of strings")

    def __call__(self, member, *args, **kwargs):
        return self.run(member, *args, **kwargs)
