"""State-space form ``ż = A z + B u``, ``y = C z + D u`` of a memjax system linearised about an
equilibrium, with named external inputs ``u`` and named outputs ``y``.

``A`` is :func:`memjax.studies.stability.linearize`'s matrix in the physical state
``z = (x, v, aux)`` (eq 58 for the integrated method, eq 22 for the classical one). The inputs
enter through the system's ``args``: an ``inject(args, u)`` function puts the input vector ``u``
where the model reads it (a road height, an external force), and ``B = ∂f/∂u``,
``C = ∂y/∂z``, ``D = ∂y/∂u`` are taken by ``jax.jacfwd`` at ``(z*, u = 0)``. Everything is a
JAX function of ``args``: batched by ``vmap``, differentiable by ``grad``/``jacfwd``.

Structurally zero eigenvalues (a coordinate without restoring force, e.g. a massless node
between a mem-inerter and a damper) are removed as :meth:`Linearization.reduced` explains,
where the outputs do not see them either: a zero column of ``A`` and of ``C``. A neutral
coordinate that an output reads (the stroke across such a node) is kept; its zero eigenvalue
then rules out a stationary response of that output, and the finite-horizon covariance still
exists (:func:`~memjax.studies.spectral.horizon_covariance`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

import memjax
from memjax.engine.internal import is_concrete
from memjax.studies.stability import Linearization, linearize, vector_field


class StateSpace(eqx.Module):
    """A linear time-invariant system ``ż = A z + B u``, ``y = C z + D u``.

    **Fields:**

    - `A`: ``(..., n, n)``; `B`: ``(..., n, p)``; `C`: ``(..., q, n)``; `D`: ``(..., q, p)``.
      Leading axes are a batch (e.g. over parameters under ``vmap``).
    - `state_names`, `input_names`, `output_names`: labels of ``z``, ``u``, ``y``.
    """

    A: Float[Array, "... n n"]
    B: Float[Array, "... n p"]
    C: Float[Array, "... q n"]
    D: Float[Array, "... q p"]
    state_names: tuple[str, ...] = eqx.field(static=True)
    input_names: tuple[str, ...] = eqx.field(static=True)
    output_names: tuple[str, ...] = eqx.field(static=True)

    def __check_init__(self):
        a, b, c, d = (np.shape(m) for m in (self.A, self.B, self.C, self.D))
        if len(a) < 2 or a[-1] != a[-2]:
            raise ValueError(f"StateSpace: A must be square (shape (..., n, n); got {a})")
        n = a[-1]
        if len(b) < 2 or b[-2] != n:
            raise ValueError(f"StateSpace: B must have {n} rows, one per state (got {b})")
        if len(c) < 2 or c[-1] != n:
            raise ValueError(f"StateSpace: C must have {n} columns, one per state (got {c})")
        if len(d) < 2 or d[-2:] != (c[-2], b[-1]):
            raise ValueError(f"StateSpace: D must have shape (..., {c[-2]}, {b[-1]}) "
                             f"(outputs × inputs; got {d})")
        for name, labels, size in (("state_names", self.state_names, n),
                                   ("input_names", self.input_names, b[-1]),
                                   ("output_names", self.output_names, c[-2])):
            if len(labels) != size:
                raise ValueError(f"StateSpace: {name} must have {size} entries (got "
                                 f"{len(labels)})")

    @property
    def n_states(self) -> int:
        return self.A.shape[-1]

    def output_index(self, names: Sequence[str]) -> tuple[int, ...]:
        """Positions of the outputs `names` (a `ValueError` names an unknown one)."""
        unknown = [k for k in names if k not in self.output_names]
        if unknown:
            raise ValueError(f"unknown outputs {unknown}; this system has "
                             f"{list(self.output_names)}")
        return tuple(self.output_names.index(k) for k in names)


def series(system: StateSpace, shaping: StateSpace) -> StateSpace:
    """The series connection: the outputs of `shaping` drive the inputs of `system`.

    With the shaping filter ``ż_f = A_f z_f + B_f w``, ``u = C_f z_f + D_f w`` the combined
    state is ``(z, z_f)``: ``A = [[A_s, B_s C_f], [0, A_f]]``, ``B = [[B_s D_f], [B_f]]``,
    ``C = [C_s, D_s C_f]``, ``D = D_s D_f``. Used to give a white-noise input the spectrum of
    a road (:func:`~memjax.paper.spectral.iso8608_filter`).

    **Arguments:**

    - `system`: inputs ``u`` (``p``), named as `shaping`'s outputs, in the same order.
    - `shaping`: a filter with ``p`` outputs.

    **Returns:**

    A :class:`StateSpace` with `shaping`'s inputs and `system`'s outputs.
    """
    if tuple(shaping.output_names) != tuple(system.input_names):
        raise ValueError(f"shaping outputs {list(shaping.output_names)} must be the system's "
                         f"inputs {list(system.input_names)}")
    a, b, c, d = system.A, system.B, system.C, system.D
    af, bf, cf, df = shaping.A, shaping.B, shaping.C, shaping.D
    batch = jnp.broadcast_shapes(a.shape[:-2], af.shape[:-2])

    def widen(m):
        return jnp.broadcast_to(m, batch + m.shape[-2:])

    a, b, c, d, af, bf, cf, df = map(widen, (a, b, c, d, af, bf, cf, df))
    zeros = jnp.zeros(batch + (af.shape[-1], a.shape[-1]), a.dtype)
    top = jnp.concatenate([a, b @ cf], axis=-1)
    bottom = jnp.concatenate([zeros, af], axis=-1)
    return StateSpace(
        A=jnp.concatenate([top, bottom], axis=-2),
        B=jnp.concatenate([b @ df, bf], axis=-2),
        C=jnp.concatenate([c, d @ cf], axis=-1), D=d @ df,
        state_names=tuple(system.state_names) + tuple(shaping.state_names),
        input_names=shaping.input_names, output_names=system.output_names)


def _removable(lin: Linearization, c, rtol: float) -> tuple[int, ...]:
    c = np.asarray(c)
    scale = max(float(np.max(np.abs(c))), np.finfo(float).tiny)
    return tuple(i for i in lin.neutral_states(rtol)
                 if float(np.max(np.abs(c[:, i]), initial=0.0)) <= rtol * scale)


def state_space(
    system,
    args,
    *,
    inject: Callable,
    input_names: Sequence[str],
    outputs: Callable,
    output_names: Sequence[str],
    x=None,
    v=None,
    aux=None,
    zeta=None,
    t: float = 0.0,
    drop: Sequence[int] | None = None,
    rtol: float = 1e-12,
) -> StateSpace:
    """The state-space form of a memjax system about the equilibrium ``(x, v, aux)``.

    **Arguments:**

    - `system`: a :class:`memjax.IntegratedLagrangian` or :class:`memjax.ClassicalLagrangian`.
    - `args`: its ``args`` at the operating point.
    - `inject`: ``inject(args, u) -> args``, the ``args`` with the inputs ``u`` (shape ``(p,)``)
      in place; ``u = 0`` is the operating point.
    - `input_names`: the ``p`` names of ``u``.
    - `outputs`: ``outputs(t, state, args) -> (q,)`` for a :class:`memjax.State` (any function
      of state and inputs; accelerations by ``system.accelerations(t, state, args)``).
    - `output_names`: the ``q`` names of ``y``.
    - `x`, `v`, `aux`, `zeta`, `t`: the equilibrium, as for
      :func:`memjax.studies.stability.linearize` (default zero).
    - `drop`: state indices to remove (default: the neutral states that no output reads, found
      on concrete values; pass them explicitly under ``vmap``/``jit``).
    - `rtol`: relative size below which a column counts as zero (for the default `drop`).

    **Returns:**

    A :class:`StateSpace` with ``state_names`` the kept states' labels.
    """
    input_names, output_names = tuple(input_names), tuple(output_names)
    if len(input_names) == 0 or len(output_names) == 0:
        raise ValueError("input_names and output_names must each name at least one signal")
    lin, b, c, d = _matrices(system, args, inject, outputs, len(input_names),
                             len(output_names), x, v, aux, zeta, t)
    if drop is None:
        if not is_concrete(lin.matrix, c):
            raise ValueError("state_space: pass drop (the state indices to remove) under "
                             "jit/vmap/grad; the default is found on concrete values only")
        drop = _removable(lin, c, rtol)
    reduced = lin.reduced(tuple(drop))
    keep = np.asarray(reduced.kept, dtype=int)
    return StateSpace(A=reduced.matrix, B=b[keep, :], C=c[:, keep], D=d,
                      state_names=reduced.labels, input_names=input_names,
                      output_names=output_names)


@eqx.filter_jit
def _matrices(system, args, inject, outputs, p, q, x, v, aux, zeta, t):
    """``(Linearization, B, C, D)`` at the equilibrium, in one compiled program."""
    lin = linearize(system, args, x=x, v=v, aux=aux, zeta=zeta, t=t)
    n = system.n_dof
    z0, u0 = lin.equilibrium, jnp.zeros(p, lin.equilibrium.dtype)
    t = jnp.asarray(t, z0.dtype)
    integrated = isinstance(system, memjax.IntegratedLagrangian)
    zeta = (jnp.zeros(n, z0.dtype) if zeta is None else zeta) if integrated else None

    def f(z, u):
        return vector_field(system, t, z, inject(args, u), zeta)

    def g(z, u):
        state = memjax.State(x=z[:n], v=z[n:2 * n], aux=z[2 * n:], zeta=zeta)
        return jnp.asarray(outputs(t, state, inject(args, u)))

    shape = jax.eval_shape(g, z0, u0).shape
    if shape != (q,):
        raise ValueError(f"outputs must return shape ({q},), one value per output name "
                         f"(got {shape})")
    b = jax.jacfwd(f, argnums=1)(z0, u0)
    c, d = jax.jacfwd(g, argnums=(0, 1))(z0, u0)
    return lin, b, c, d
