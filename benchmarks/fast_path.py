"""The fast path for batched shimmy pulse runs, and the reference it is checked against.

Everything here calls :func:`memjax.simulate_batch` or :func:`memjax.simulate` on the model of
:mod:`memjax.models.shimmy`, whose equations of motion memjax derives from the integrated Lagrangian
L̄ by autodiff; nothing model-specific is written out. What makes it fast is only how the
solve is set up:

- **Lockstep** (:func:`memjax.simulate_batch`): one ``lax.scan`` over the fixed steps for the
  whole batch, the batch as the trailing axis of every array, the derived vector field
  evaluated as element-wise operations on batch vectors, the Runge-Kutta stages unrolled,
  the save times laid out on the steps. The
  ``"fast_vmap"`` kind is the same method as ``jax.vmap`` of :func:`memjax.simulate`, kept for
  comparison.

- **Fixed steps** (``steps=``, ``diffrax.StepTo``): ``Tsit5`` with a 2 ms step, the largest that
  keeps every PTP indicator within 1e-6 relative of the adaptive ``rtol = 1e-9`` reference
  (measured over no to full load and initial angles 0.01-0.03 rad: 6.5e-7 to 7.8e-7; 2.08 ms
  gives 1.1e-6, 2.5 ms 4.5e-6, and at 4 ms the stiff node mode, up to ~1000/s at large
  strokes, is unstable). Adaptive ``rtol = 1e-6, atol = 1e-9`` takes ~1000 steps but misses
  by ~6e-4 on the body acceleration; tighter adaptive settings with 1300-2000 steps still
  missed by 3e-6 to 2e-5 on some of those cases: the error control does not see the
  interpolation to the 1 ms grid or the indicators' sensitivity. Fixed steps also make a
  vmapped batch march in exact lockstep: no member waits for a slower one.
- **Save only what the indicators need** (``save_fn=``): the nine indicator signals (two of
  them accelerations) are evaluated inside the solve at the 1 ms save times, instead of
  keeping the 29-component state and evaluating the accelerations in a second pass.
- **Reduce inside the loop** (``reduction=memjax.Extrema()``): the running maximum and minimum
  of each signal over the save times, instead of the ``(B, 5001, 9)`` history that the PTP
  would be taken from afterwards (``kind="fast_history"`` keeps it, for comparison).
- **The detected mass-matrix structure** of :func:`memjax.models.shimmy.integrated_system`.

The indicators are those of :func:`memjax.models.shimmy.time_series` (PTP over the 1 ms save grid of
:func:`memjax.models.shimmy.simulate_shimmy`): maximum minus minimum of the saved signals.
"""

from __future__ import annotations

import functools

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import memjax
from memjax.models.shimmy import (
    INDICATORS,
    ShimmyParams,
    indicator_signals,
    initial_state,
    integrated_system,
    pulse_road,
)

#: The pulse workload: 5 s (``ShimmyParams.pulse_duration``), indicators on a 1 ms grid.
T1 = 5.0
SAVE_DT = 1e-3
#: Fixed Tsit5 steps per second of simulated time for the fast path (h = 2 ms).
STEPS_PER_SECOND = 500
#: Tolerances of the adaptive reference and of the adaptive rtol-1e-6 variant.
REFERENCE_TOLS = (1e-9, 1e-12)
ADAPTIVE_TOLS = (1e-6, 1e-9)


def save_times(t1: float = T1) -> np.ndarray:
    """The 1 ms save grid, as NumPy values (concrete: :func:`memjax.simulate_batch` lays the
    save times out on its steps when it compiles)."""
    return np.linspace(0.0, t1, int(round(t1 / SAVE_DT)) + 1)


def ptp(signals, valid):
    """PTP of ``(T, 9)`` signals over the save times of the valid window."""
    return memjax.masked_ptp(signals, valid[:, None], axis=0)


def solve_options(kind: str, t1: float = T1) -> dict:
    """Keyword arguments of :func:`memjax.simulate` for ``"fast"``/``"fast_vmap"`` (fixed 2 ms
    steps), ``"adaptive"`` (rtol 1e-6) or ``"reference"`` (rtol 1e-9)."""
    if kind in ("fast", "fast_vmap"):
        return dict(solver=diffrax.Tsit5(), steps=int(round(t1 * STEPS_PER_SECOND)))
    if kind == "adaptive":
        return dict(solver=diffrax.Tsit5(), rtol=ADAPTIVE_TOLS[0], atol=ADAPTIVE_TOLS[1])
    if kind == "reference":
        return dict(solver=diffrax.Tsit5(), rtol=REFERENCE_TOLS[0], atol=REFERENCE_TOLS[1],
                    max_steps=200_000)
    raise ValueError(f"kind must be 'fast', 'fast_vmap', 'adaptive' or 'reference' "
                     f"(got {kind!r})")


def pulse_run(params: ShimmyParams, kind: str = "fast", t1: float = T1, adjoint=None):
    """One pulse run (``pulse_road(params)``), saving only the indicator signals."""
    road = pulse_road(params)
    return memjax.simulate(integrated_system(), initial_state(params), (params, road), t1=t1,
                           ts=save_times(t1), save_fn=indicator_signals, adjoint=adjoint,
                           **solve_options(kind, t1))


def pulse_batch(params: ShimmyParams, t1: float = T1, save_fn=None, reduction=None,
                checkpoint: bool = True):
    """A batch of pulse runs in lockstep (:func:`memjax.simulate_batch`, fixed 2 ms steps),
    saving ``save_fn`` (default the nine indicator signals) at the 1 ms save times, or folding
    them into `reduction`; `checkpoint` as in :func:`memjax.simulate_batch`."""
    roads = jax.vmap(pulse_road)(params)
    states = jax.vmap(initial_state)(params)
    return memjax.simulate_batch(
        integrated_system(), states, (params, roads), t1=t1, ts=save_times(t1),
        steps=int(round(t1 * STEPS_PER_SECOND)), solver=diffrax.Tsit5(),
        save_fn=indicator_signals if save_fn is None else save_fn, reduction=reduction,
        checkpoint=checkpoint)


@functools.partial(jax.jit, static_argnames=("kind", "t1"))
def pulse_ptp(params: ShimmyParams, kind: str = "fast", t1: float = T1):
    """PTP indicators ``(B, 9)`` and status ``(B,)`` of a batch of pulse runs; `params` has a
    leading batch axis on every array leaf (see :func:`batch_params`). ``kind="fast"`` runs
    the batch in lockstep (:func:`pulse_batch`) with the extrema taken inside the loop,
    ``"fast_history"`` the same keeping the saved history and taking the PTP from it; the
    other kinds are ``jax.vmap`` of :func:`pulse_run`."""
    if kind == "fast":
        sol = pulse_batch(params, t1, reduction=memjax.Extrema())
        high, low = sol.saved
        return high - low, sol.status
    if kind == "fast_history":
        sol = pulse_batch(params, t1)
        return jax.vmap(ptp)(sol.saved, sol.valid), sol.status

    def one(p):
        sol = pulse_run(p, kind, t1)
        return ptp(sol.saved, sol.valid), sol.status

    return jax.vmap(one)(params)


def batch_params(m_b, theta0, base: ShimmyParams | None = None) -> ShimmyParams:
    """A batch of parameter sets: sprung mass `m_b` (the load) and initial shimmy angle
    ``θ1(0) = θ2(0) = theta0`` varied, everything else from `base` (default parameters)."""
    base = ShimmyParams() if base is None else base
    m_b, theta0 = jnp.asarray(m_b, float), jnp.asarray(theta0, float)
    size = m_b.shape[0]
    batched = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (size,) + a.shape), base)
    return eqx.tree_at(lambda p: (p.m_b, p.theta1_0, p.theta2_0), batched,
                       (m_b, theta0, theta0))


def sweep_grid(size: int) -> tuple:
    """`size` (load, initial angle) pairs spread over no to full load and 0.01-0.03 rad."""
    k = jnp.arange(size)
    golden = (k * 0.6180339887498949) % 1.0
    return 600.0 + 360.0 * (k + 0.5) / size, 0.01 + 0.02 * golden


def indicator_dict(values) -> dict:
    return {name: float(v) for name, v in zip(INDICATORS, values)}
