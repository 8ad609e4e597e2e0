"""A test programme: the rig records a fit uses, and their simulated histories."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ...models.rig import KINDS, MultiSine, Rig, simulate_rig


class Record(eqx.Module):
    """One rig record: which variant, and its excitation.

    **Fields:**

    - `kind`: ``"displacement"`` (base motion u(t) [m]) or ``"force"`` (force on the mass [N]).
    - `excitation`: a :class:`~memjax.models.rig.MultiSine`.
    """

    kind: str = eqx.field(static=True)
    excitation: MultiSine

    def __check_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Record: kind must be one of {KINDS} (got {self.kind!r})")


class Programme(eqx.Module):
    """The records of a test and how each is sampled and integrated (the sampling and the
    steps are static: a new value recompiles).

    **Fields:**

    - `records`: tuple of :class:`Record`.
    - `rig`: the rig's mass, spring and damper.
    - `duration`: record length [s].
    - `samples`: save times per record (the measurement rate is ``(samples − 1) / duration``).
    - `steps`: equal Tsit5 steps per record (see ``simulate_rig``).
    """

    records: tuple
    rig: Rig = eqx.field(default_factory=Rig)
    duration: float = eqx.field(static=True, default=4.0)
    samples: int = eqx.field(static=True, default=201)
    steps: int = eqx.field(static=True, default=800)

    def __check_init__(self):
        if not (isinstance(self.records, tuple) and len(self.records) > 0
                and all(isinstance(r, Record) for r in self.records)):
            raise ValueError("Programme: records must be a non-empty tuple of Record")

    @property
    def shape(self) -> tuple[int, int, int]:
        """Shape of its histories: (records, 2, samples)."""
        return (len(self.records), 2, self.samples)

    def simulate(self, device, *, forward_mode: bool = False) -> Float[Array, "R 2 T"]:
        """Stroke and force histories ``(records, [stroke, force], samples)`` of `device`;
        NaN where a run left the device's domain (its valid window ended)."""
        out = []
        for record in self.records:
            h = simulate_rig(device, record.excitation, rig=self.rig, kind=record.kind,
                             duration=self.duration, samples=self.samples, steps=self.steps,
                             forward_mode=forward_mode)
            out.append(jnp.where(h.valid, h.signals(), jnp.nan))
        return jnp.stack(out)

    def times(self) -> Float[Array, " T"]:
        """The save times [s]."""
        return jnp.linspace(0.0, self.duration, self.samples)


def _sines(amplitudes, frequencies, phases, offset=0.0):
    return MultiSine(jnp.asarray(amplitudes, float), jnp.asarray(frequencies, float),
                     jnp.asarray(phases, float), offset=offset)


#: The training programme (not from the paper; chosen so that the fluid mem-inerter's strokes
#: cover about ±0.04 m, the range the shimmy model's pulse run reaches): a displacement-driven
#: record of three sines (0.7, 1.9, 4.3 Hz; the rig's resonance is near 1 Hz) and a
#: force-driven one whose −10 N offset holds the device at negative strokes, which the
#: displacement-driven record, because of the law's asymmetry, barely reaches.
TRAINING_RECORDS = (
    Record("displacement", _sines([0.034, 0.0204, 0.0102], [0.7, 1.9, 4.3], [0.0, 1.0, 2.0])),
    Record("force", _sines([12.0, 8.0, 6.0], [0.7, 1.9, 4.3], [0.0, 1.0, 2.0], offset=-10.0)),
)
#: An out-of-sample programme: other frequencies (four sines from 0.5 to 5.9 Hz), other
#: amplitudes and phases, and another force offset.
VALIDATION_RECORDS = (
    Record("displacement", _sines([0.022, 0.012, 0.008, 0.004], [0.5, 1.3, 2.7, 5.9],
                                  [0.4, 2.1, 0.3, 1.7])),
    Record("force", _sines([9.0, 7.0, 4.0, 3.0], [0.5, 1.3, 2.7, 5.9], [1.2, 0.2, 2.5, 0.9],
                           offset=-6.0)),
)
