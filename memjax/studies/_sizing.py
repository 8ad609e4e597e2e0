"""Gradient-based sizing of the fluid mem-inerter geometry (paper Section 6.1, eqs 52-57).

The design variables are fields of :class:`memjax.elements.FluidMemInerter` (by default the
piston diameter ``D``, the helix pitch ``P_h`` and the channel radius ``r_h``; the rod diameter
``d``, piston width ``w`` and density ``rho`` are held at the initial device's values unless
named in `free`). Feasibility has two parts:

- **Geometric bounds**, kept exactly by reparameterisation: each free variable is a sigmoid of an
  unconstrained variable ``u`` between its bounds, ``p = lo + (hi − lo) σ(u)``, and the channel
  radius's upper bound also follows the other sizes, ``hi_r = min(r_h_hi, (D − d)/4, P_h/2)``:
  the channel (diameter ``2 r_h``) must fit in the annulus between rod and piston wall,
  ``2 r_h < (D − d)/2``, and between two turns of the helix, ``2 r_h < P_h``. The rod must be
  thinner than the piston, ``d < D``, which the bounds guarantee (``d_hi < D_lo`` is checked).
  The element states these conditions (``FluidMemInerter.geometry_slacks``,
  ``FluidMemInerter.max_channel_radius``); the sizing and the grid use them from there.
  Every ``u`` maps to a valid device, so any optax transformation can run on ``u`` unchanged.
- **Stroke margin**, kept by an extreme barrier with step halving, optionally smoothed by a
  logarithmic barrier: the peak stroke over all operating conditions must stay below
  ``max_stroke − margin`` (``max_stroke = w/2``, where the inertance ``B(x) = (b0/2)(w − 2x)``
  vanishes, eq 53). With the normalised slack ``s = (max_stroke − margin − peak) / max_stroke``
  the minimised loss is

      loss(u) = J(u) / |J(u0)| − μ log s(u)    if s(u) > 0,    +inf otherwise.

  A step that the optimiser proposes onto ``loss = +inf`` (or onto a non-finite objective or
  gradient, e.g. a failed simulation) is halved until it lands inside, at most `max_halvings`
  times; the optimiser's state is the one it returned, so any optax transformation works
  unchanged. Every iterate is therefore strictly feasible. If no fraction of a step down to
  ``2**-max_halvings`` is feasible, the run stops (``SizingResult.stalled``): the iterate is then
  on the constraint, up to ``2**-max_halvings`` of a step.

  With the default ``μ = 0`` the constraint acts only as a wall: a first-order optimiser walks up
  to it and stays, which reaches an active constraint's optimum to within the halving
  resolution. A ``μ > 0`` (or a schedule ``μ(step)``) adds gradient information before the wall
  is reached, at the price of a barrier optimum of order ``μ / |dJ/ds|`` inside the constraint
  and, with momentum optimisers such as Adam at a fixed learning rate, of iterates bouncing
  off the steep barrier (docs/performance.md has a measurement on the stroke-bound Figure 4
  problem of ``tests/studies/test_sizing.py``).

The reported optimum is the iterate with the lowest objective ``J`` (all iterates are feasible).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Callable, Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import xarray as xr

from ..elements import FluidMemInerter
from ._progress import tqdm
from ._sensitivity import adjoint_for, resolve_mode
from ._spec import Grid
from ._sweep import run_sweep

GEOMETRY = FluidMemInerter.GEOMETRY
DEFAULT_FREE = ("D", "P_h", "r_h")
#: Default bounds of a free variable relative to its initial value: ``(0.5 p0, 2 p0)``.
DEFAULT_BOUND_FACTORS = (0.5, 2.0)


def _split_objective(out):
    if isinstance(out, tuple):
        if len(out) != 2:
            raise ValueError("objective must return J or (J, peak_stroke)")
        return jnp.asarray(out[0]), jnp.asarray(out[1])
    return jnp.asarray(out), None


def _between(lo, hi, u):
    return lo + (hi - lo) * jax.nn.sigmoid(u)


class _Geometry(eqx.Module):
    """Map between unconstrained variables ``u`` and a feasible device (module docstring)."""

    free: tuple[str, ...] = eqx.field(static=True)
    lo: dict
    hi: dict
    fixed: dict

    def device(self, u: dict) -> FluidMemInerter:
        values = dict(self.fixed)
        for name in self.free:
            if name != "r_h":
                values[name] = _between(self.lo[name], self.hi[name], u[name])
        if "r_h" in self.free:  # last: its upper bound follows D, d and P_h
            values["r_h"] = _between(self.lo["r_h"], self.hi_r_h(values), u["r_h"])
        return FluidMemInerter(**values)

    def hi_r_h(self, values):
        return jnp.minimum(self.hi["r_h"], FluidMemInerter.max_channel_radius(
            values["D"], values["d"], values["P_h"]))

    def inverse(self, device: FluidMemInerter) -> dict:
        values = {name: jnp.asarray(getattr(device, name), float) for name in GEOMETRY}
        u = {}
        for name in self.free:
            lo = self.lo[name]
            hi = self.hi_r_h(values) if name == "r_h" else self.hi[name]
            frac = (values[name] - lo) / (hi - lo)
            u[name] = jnp.log(frac) - jnp.log1p(-frac)
        return u


def constraint_slacks(device: FluidMemInerter, peak_stroke=None, *, stroke_margin: float,
                      bounds: Mapping[str, tuple[float, float]] | None = None) -> dict:
    """Normalised slacks of every constraint of the sizing problem (> 0: satisfied, 0: active).

    ``stroke``: ``(w/2 − margin − peak) / (w/2)``; the geometry slacks of
    :meth:`FluidMemInerter.geometry_slacks` (``d<D``, ``channel_in_annulus``,
    ``channel_in_pitch``); for each
    bounded variable ``{name}>=lo`` and ``{name}<=hi``: the distance to the bound over the
    width of the bounds.
    """
    slacks = {name: float(v) for name, v in device.geometry_slacks().items()}
    if peak_stroke is not None:
        half = float(device.max_stroke)
        slacks["stroke"] = (half - stroke_margin - float(peak_stroke)) / half
    for name, (lo, hi) in (bounds or {}).items():
        p = float(getattr(device, name))
        slacks[f"{name}>=lo"] = (p - lo) / (hi - lo)
        slacks[f"{name}<=hi"] = (hi - p) / (hi - lo)
    return slacks


@dataclasses.dataclass(frozen=True)
class SizingResult:
    """What :func:`size_meminerter` returns.

    **Fields:**

    - `device`: the optimum :class:`~memjax.elements.FluidMemInerter` (the iterate with the
      lowest objective; every iterate is feasible).
    - `objective`: ``J`` at the optimum (without the barrier term).
    - `peak_stroke`: peak stroke at the optimum (``None`` without a stroke constraint).
    - `history`: ``xarray.Dataset`` over dimension ``step`` (0 = initial design) with
      ``objective``, ``loss``, ``peak_stroke``, ``barrier_weight``, ``halvings`` and every
      geometry field.
    - `slacks`: normalised constraint slacks at the optimum (:func:`constraint_slacks`).
    - `active`: names of the constraints whose slack is below `active_tol`.
    - `step`: the step of the optimum.
    - `stalled`: whether the run stopped before `steps` because no halved step was feasible.
    """

    device: FluidMemInerter
    objective: float
    peak_stroke: float | None
    history: xr.Dataset
    slacks: dict
    active: tuple[str, ...]
    step: int
    stalled: bool


def _bounds(device, free, bounds):
    bounds = dict(bounds or {})
    unknown = sorted(set(bounds) - set(free))
    if unknown:
        raise ValueError(f"bounds given for {unknown}, which are not free ({free})")
    out = {}
    for name in free:
        p0 = float(getattr(device, name))
        lo, hi = bounds.get(name, (DEFAULT_BOUND_FACTORS[0] * p0, DEFAULT_BOUND_FACTORS[1] * p0))
        if not (0 < lo < hi and np.isfinite(hi)):
            raise ValueError(f"bounds[{name!r}] must satisfy 0 < lo < hi (got ({lo}, {hi}))")
        if not lo < p0 < hi:
            raise ValueError(f"the initial {name} = {p0} must lie strictly inside its bounds "
                             f"({lo}, {hi})")
        out[name] = (float(lo), float(hi))
    return out


def _check_geometry_bounds(device, box):
    def rng(name):
        return box.get(name, (float(getattr(device, name)),) * 2)

    (d_lo, d_hi), (D_lo, _), (P_lo, _), (r_lo, _) = map(rng, ("d", "D", "P_h", "r_h"))
    if not d_hi < D_lo:
        raise ValueError(f"the bounds must keep d < D: need d_hi ({d_hi}) < D_lo ({D_lo})")
    r_max = float(FluidMemInerter.max_channel_radius(D_lo, d_hi, P_lo))
    if "r_h" in box and not r_lo < r_max:
        raise ValueError(f"r_h's lower bound ({r_lo}) must admit a channel at the smallest "
                         f"sizes: r_h_lo < min((D_lo - d_hi)/4, P_h_lo/2) = {r_max}")


def _takes_adjoint(objective) -> bool:
    """Whether ``objective(device, adjoint=...)`` is accepted (then it can serve both modes)."""
    try:
        return "adjoint" in inspect.signature(objective).parameters
    except (TypeError, ValueError):
        return False


def sizing_mode(objective, free, mode: str) -> str:
    """The derivative mode of :func:`size_meminerter`: `mode`, or for ``"auto"`` forward mode
    for at most four (:data:`~memjax.studies.internal.AUTO_FORWARD_MAX`) free fields if the
    objective takes an ``adjoint`` (forward mode needs ``diffrax.ForwardMode()`` in its
    ``memjax.simulate`` calls), else reverse mode."""
    if mode == "auto" and not _takes_adjoint(objective):
        return "reverse"
    mode = resolve_mode(mode, len(free))
    if mode == "forward" and not _takes_adjoint(objective):
        raise ValueError("mode='forward' needs an objective(device, adjoint) that hands the "
                         "adjoint to every memjax.simulate call")
    return mode


@eqx.filter_jit
def _loss_and_grad(objective, geometry, u, j0, mu, margin, mode):
    structure = {}
    if _takes_adjoint(objective):
        adjoint = adjoint_for(mode)
        objective = functools.partial(objective, adjoint=adjoint)

    def loss(u_):
        device = geometry.device(u_)
        j, peak = _split_objective(objective(device))
        structure["has_stroke"] = peak is not None
        value = j / j0
        if peak is None:
            return value, (j, jnp.nan)
        slack = (device.max_stroke - margin - peak) / device.max_stroke
        barrier = -mu * jnp.log(jnp.where(slack > 0, slack, 1.0))
        return jnp.where(slack > 0, value + barrier, jnp.inf), (j, peak)

    if mode == "forward":
        def loss_and_aux(u_):
            value, aux = loss(u_)
            return value, (value, aux)

        grad, (value, (j, peak)) = jax.jacfwd(loss_and_aux, has_aux=True)(u)
    else:
        (value, (j, peak)), grad = jax.value_and_grad(loss, has_aux=True)(u)
    # The last output, a Python bool seen while tracing, is returned as is by filter_jit.
    return value, grad, j, peak, structure["has_stroke"]


def size_meminerter(
    objective: Callable[[FluidMemInerter], jax.Array | tuple[jax.Array, jax.Array]],
    device: FluidMemInerter,
    optimizer: optax.GradientTransformation,
    *,
    steps: int = 100,
    free: Sequence[str] = DEFAULT_FREE,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    stroke_margin: float = 0.005,
    barrier: float | Callable[[int], float] = 0.0,
    max_halvings: int = 20,
    active_tol: float = 1e-2,
    progress: bool = False,
    mode: str = "auto",
) -> SizingResult:
    """Minimise a design objective over the mem-inerter geometry with any optax optimiser.

    See the docstring of memjax/studies/_sizing.py for the geometric bounds, their
    reparameterisation and the stroke-margin barrier.

    **Arguments:**

    - `objective`: ``objective(device) -> J`` or ``-> (J, peak_stroke)``, a JAX function of a
      :class:`~memjax.elements.FluidMemInerter`, e.g. a weighted RMS acceleration over a set of
      operating conditions (vmapped inside) with the peak stroke over all of them. Returning
      the peak stroke switches the stroke-margin constraint on. Use fixed steps
      (``simulate(..., steps=N)``) so that J is a smooth function of the geometry. A design
      whose runs stop early (status != 0) must give a non-finite J (e.g.
      ``jnp.where(status == 0, J, jnp.inf)``): a stopped run's summaries cover its valid
      window only, so its peak stroke stays below the limit it hit. Compiled once (with its
      gradient) per objective function object.
    - `device`: the initial design (strictly inside the bounds and, with a stroke constraint,
      strictly feasible); its non-free fields are held fixed.
    - `optimizer`: any ``optax.GradientTransformation`` (e.g. ``optax.adam(0.05)``). It acts on
      the unconstrained variables ``u``, which are of order 1 whatever the units.
    - `steps`: optimiser steps.
    - `free`: the geometry fields to design (any of ``D, d, r_h, P_h, w, rho``).
    - `bounds`: ``{name: (lo, hi)}`` per free field (default ``(0.5 p0, 2 p0)``).
    - `stroke_margin`: required distance [m] between the peak stroke and ``w/2``.
    - `barrier`: log-barrier weight μ >= 0, or a schedule ``μ(step)`` (e.g. an optax schedule).
    - `max_halvings`: halvings of a step before the run stops.
    - `active_tol`: a constraint with normalised slack below this is reported active.
    - `progress`: show a tqdm bar.
    - `mode`: how the gradient is taken: ``"auto"`` (default: forward mode for at most
      four free fields if `objective` accepts an
      ``adjoint`` keyword, which it must hand to every ``memjax.simulate`` call, else reverse
      mode), ``"forward"`` or ``"reverse"``. An objective built on
      :func:`memjax.simulate_batch` works in both modes without an ``adjoint``.

    **Returns:**

    A :class:`SizingResult`.
    """
    free = tuple(free)
    if not free or not set(free) <= set(GEOMETRY):
        raise ValueError(f"free must name fields of FluidMemInerter {GEOMETRY} (got {free})")
    if not (isinstance(steps, int) and steps >= 0):
        raise ValueError(f"steps must be an integer >= 0 (got {steps!r})")
    if not (isinstance(max_halvings, int) and max_halvings >= 0):
        raise ValueError(f"max_halvings must be an integer >= 0 (got {max_halvings!r})")
    mode = sizing_mode(objective, free, mode)
    weight = barrier if callable(barrier) else (lambda step: barrier)
    if not float(weight(0)) >= 0:
        raise ValueError(f"barrier must be >= 0 (got {weight(0)})")
    box = _bounds(device, free, bounds)
    _check_geometry_bounds(device, box)
    geometry = _Geometry(free=free, lo={n: jnp.asarray(box[n][0], float) for n in free},
                         hi={n: jnp.asarray(box[n][1], float) for n in free},
                         fixed={n: jnp.asarray(getattr(device, n), float) for n in GEOMETRY})
    margin = jnp.asarray(stroke_margin, float)

    def evaluate(u_, j0, k):
        # Every argument is a strongly typed array: one compilation serves every call.
        value, grad, j, peak, has_stroke = _loss_and_grad(
            objective, geometry, u_, j0, jnp.asarray(weight(k), float), margin, mode)
        finite = np.isfinite(float(value)) and all(
            np.isfinite(np.asarray(g)).all() for g in jax.tree.leaves(grad))
        return finite, (u_, value, grad, j, peak, float(weight(k))), has_stroke

    u = geometry.inverse(device)
    j0, has_stroke = _normalisation(evaluate, u, device, stroke_margin)
    rows, stalled = _descend(evaluate, optimizer, u, j0, steps=steps,
                             max_halvings=max_halvings, progress=progress)
    return _result(rows, geometry, has_stroke, stalled, box=box, stroke_margin=stroke_margin,
                   active_tol=active_tol)


def _normalisation(evaluate, u, device, stroke_margin):
    """``|J|`` at the initial design (the loss's scale) and whether the objective returns a
    peak stroke; raises unless that design is finite, non-zero and strictly feasible."""
    _, (_, value, _, j, peak, _), has_stroke = evaluate(u, jnp.asarray(1.0, float), 0)
    if not np.isfinite(float(j)) or float(j) == 0:
        raise ValueError(f"the objective at the initial design must be finite and non-zero "
                         f"(got {float(j)})")
    if not np.isfinite(float(value)):
        raise ValueError(f"the initial design violates the stroke margin (peak stroke "
                         f"{float(peak)} m, limit {float(device.max_stroke) - stroke_margin} m):"
                         " the barrier needs a strictly feasible start")
    return jnp.abs(j), has_stroke


def _descend(evaluate, optimizer, u, j0, *, steps, max_halvings, progress):
    """The optimiser's steps, each halved until loss and gradient are finite: the rows
    ``(u, loss, grad, J, peak, barrier weight, halvings)`` from the start, and whether a step
    found no finite point within `max_halvings`."""
    _, current, _ = evaluate(u, j0, 0)
    rows = [current + (0,)]
    state = optimizer.init(u)
    stalled = False
    with tqdm(total=steps, disable=not progress, desc="sizing", unit="step") as bar:
        for k in range(1, steps + 1):
            u, grad = current[0], current[2]
            updates, state = optimizer.update(grad, state, u)
            for halvings in range(max_halvings + 1):
                step = jax.tree.map(lambda x, h=halvings: x * 0.5**h, updates)
                finite, candidate, _ = evaluate(optax.apply_updates(u, step), j0, k)
                if finite:
                    break
            if not finite:
                stalled = True
                break
            current = candidate
            rows.append(current + (halvings,))
            bar.update(1)
    return rows, stalled


def _result(rows, geometry, has_stroke, stalled, *, box, stroke_margin, active_tol):
    """The :class:`SizingResult` of the rows of :func:`_descend`: the best design visited,
    its slacks and the history."""
    devices = [geometry.device(r[0]) for r in rows]
    objectives = np.array([float(r[3]) for r in rows])
    peaks = np.array([float(r[4]) for r in rows])
    history = xr.Dataset(
        {"objective": ("step", objectives), "loss": ("step", [float(r[1]) for r in rows]),
         "peak_stroke": ("step", peaks), "barrier_weight": ("step", [r[5] for r in rows]),
         "halvings": ("step", [r[6] for r in rows]),
         **{name: ("step", [float(getattr(dv, name)) for dv in devices]) for name in GEOMETRY}},
        coords={"step": np.arange(len(rows))})
    best = int(np.argmin(objectives))
    slacks = constraint_slacks(devices[best], peaks[best] if has_stroke else None,
                               stroke_margin=stroke_margin, bounds=box)
    return SizingResult(device=devices[best], objective=float(objectives[best]),
                        peak_stroke=float(peaks[best]) if has_stroke else None, history=history,
                        slacks=slacks, active=tuple(k for k, s in slacks.items() if s < active_tol),
                        step=best, stalled=stalled)


@dataclasses.dataclass(frozen=True)
class GridSearchResult:
    """What :func:`grid_search` returns.

    **Fields:**

    - `device`: the best feasible grid point (``None`` if no point is feasible).
    - `objective`: its ``J``; `peak_stroke`: its peak stroke (``None`` without constraint).
    - `results`: the whole sweep (``objective``, ``peak_stroke``, ``feasible``, ``status``,
      ``failed`` over one dimension per free variable).
    """

    device: FluidMemInerter | None
    objective: float
    peak_stroke: float | None
    results: xr.Dataset


class _GridMember(eqx.Module):
    objective: Callable = eqx.field(static=True)
    fixed: dict
    margin: jax.Array

    def __call__(self, member):
        values = {**self.fixed, **member}
        device = FluidMemInerter(**values)
        j, peak = _split_objective(self.objective(device))
        # Traced (run_sweep vmaps the members): the device is built without its construction
        # check, and infeasible grid points are flagged here from its geometry slacks.
        feasible = jnp.isfinite(j)
        for slack in device.geometry_slacks().values():
            feasible &= slack > 0
        out = {"objective": j}
        if peak is not None:
            feasible &= peak < device.max_stroke - self.margin
            out["peak_stroke"] = peak
        out["feasible"] = feasible
        return out


def grid_search(
    objective: Callable[[FluidMemInerter], jax.Array | tuple[jax.Array, jax.Array]],
    bounds: Mapping[str, tuple[float, float]],
    n: int = 10,
    *,
    device: FluidMemInerter | None = None,
    stroke_margin: float = 0.005,
    chunk_size: int = 250,
    progress: bool = False,
) -> GridSearchResult:
    """Coarse comparison for :func:`size_meminerter`: evaluate the objective on the
    ``n × n × ...`` grid of ``linspace(lo, hi, n)`` over each bounded variable (10×10×10 for
    the default ``D, P_h, r_h``) with :func:`run_sweep`, and return the best point that
    satisfies every constraint (``d < D``, the channel fits: ``2 r_h < (D − d)/2`` and
    ``2 r_h < P_h``, the stroke margin, a finite objective).

    **Arguments:**

    - `objective`: as for :func:`size_meminerter`.
    - `bounds`: ``{name: (lo, hi)}``: the grid's variables and ranges.
    - `n`: points per variable.
    - `device`: supplies the fields that are not in `bounds` (default: Table 1 device).
    - `stroke_margin`: as for :func:`size_meminerter`.
    - `chunk_size`, `progress`: passed to :func:`run_sweep`.

    **Returns:**

    A :class:`GridSearchResult`.
    """
    device = FluidMemInerter() if device is None else device
    unknown = sorted(set(bounds) - set(GEOMETRY))
    if unknown:
        raise ValueError(f"bounds name {unknown}, which are not fields of FluidMemInerter")
    fixed = {name: jnp.asarray(getattr(device, name), float) for name in GEOMETRY
             if name not in bounds}
    grid = Grid(**{name: np.linspace(lo, hi, n) for name, (lo, hi) in bounds.items()})
    member = _GridMember(objective, fixed, jnp.asarray(stroke_margin, float))
    results = run_sweep(member, grid, chunk_size=chunk_size, progress=progress)
    ok = results["feasible"] & ~results["failed"]
    results["feasible"] = ok
    has_stroke = "peak_stroke" in results
    if not bool(ok.any()):
        return GridSearchResult(None, float("nan"), None, results)
    flat = results["objective"].where(ok).stack(point=grid.dims)
    best = flat.isel(point=int(flat.argmin("point")))
    values = {**{k: float(v) for k, v in fixed.items()},
              **{name: float(best[name]) for name in grid.dims}}
    peak = float(results["peak_stroke"].sel({n_: values[n_] for n_ in grid.dims})) \
        if has_stroke else None
    return GridSearchResult(FluidMemInerter(**values), float(best), peak, results)
