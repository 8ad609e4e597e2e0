"""Self-adjointness (Helmholtz) conditions for A(x, ẋ) ẍ + B(x, ẋ) = 0 (paper eqs 29-33).

A system of second-order equations A_ij(x, ẋ) ẍ_j + B_i(x, ẋ) = 0 (eq 29) comes from a
Lagrangian L(x, ẋ), with A the Hessian ∂²L/∂ẋ∂ẋ and no multiplier, only if (30)-(33) hold:

- (30) A_ij = A_ji;
- (31) ∂A_ik/∂ẋ_j = ∂A_jk/∂ẋ_i;
- (32) ∂B_i/∂x_j − ∂B_j/∂x_i = ½ ∂/∂x_k (∂B_i/∂ẋ_j − ∂B_j/∂ẋ_i) ẋ_k;
- (33) ∂B_i/∂ẋ_j + ∂B_j/∂ẋ_i = 2 (∂A_ij/∂x_k) ẋ_k.

With A independent of x, (33) reduces to eq 13, which a damper violates (Section 3.2); the
classical mem-inerter equation (25) violates (33) through its Ḃ_M ẋ term (Section 4.2).
"""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import dataclasses
from collections.abc import Callable, Mapping
from types import MappingProxyType

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

_CONDITIONS = ("eq30", "eq31", "eq32", "eq33")
_TEXT = {
    "eq30": "A_ij = A_ji",
    "eq31": "dA_ik/dxdot_j = dA_jk/dxdot_i",
    "eq32": "dB_i/dx_j - dB_j/dx_i = 1/2 d/dx_k (dB_i/dxdot_j - dB_j/dxdot_i) xdot_k",
    "eq33": "dB_i/dxdot_j + dB_j/dxdot_i = 2 dA_ij/dx_k xdot_k",
}


@dataclasses.dataclass(frozen=True)
class ConditionResidual:
    """Residual of one integrability condition over all samples.

    **Attributes:**

    - `name`: "eq30", "eq31", "eq32" or "eq33".
    - `abs_residual`: max over samples and index tuples of |lhs − rhs|.
    - `rel_residual`: max of |lhs − rhs| / scale, where scale is the sum of the absolute values
      of the individual terms of the condition (0 where every term vanishes); by the triangle
      inequality it lies in [0, 1], 1 meaning lhs and rhs share nothing.
    - `passed`: whether |lhs − rhs| <= atol + rtol · scale at every sample and index (NaN
      fails).
    """

    name: str
    abs_residual: float
    rel_residual: float
    passed: bool


@dataclasses.dataclass(frozen=True, eq=False)
class SelfAdjointReport:
    """Result of `check_self_adjoint`.

    **Attributes:**

    - `conditions`: read-only mapping from "eq30".."eq33" to `ConditionResidual`.
    - `rtol`, `atol`: the tolerances used.
    - `num_samples`: number of (x, ẋ) samples evaluated.
    """

    conditions: Mapping[str, ConditionResidual]
    rtol: float
    atol: float
    num_samples: int

    @property
    def failed(self) -> tuple[str, ...]:
        """Names of the violated conditions, in equation order."""
        return tuple(name for name, c in self.conditions.items() if not c.passed)

    @property
    def is_self_adjoint(self) -> bool:
        """Whether (30)-(33) hold at every sample, i.e. a Lagrangian is not ruled out."""
        return not self.failed

    def __str__(self) -> str:
        verdict = "self-adjoint" if self.is_self_adjoint else "NOT self-adjoint"
        lines = [
            f"SelfAdjointReport: {verdict} over {self.num_samples} samples "
            f"(rtol={self.rtol:g}, atol={self.atol:g})"
        ]
        for c in self.conditions.values():
            status = "ok  " if c.passed else "FAIL"
            lines.append(
                f"  {c.name} {status} abs={c.abs_residual:.3e} rel={c.rel_residual:.3e}  "
                f"{_TEXT[c.name]}"
            )
        return "\n".join(lines)


def _terms(A, B, x, xdot):
    """(lhs, rhs, scale) of each condition at one sample, as arrays of matching shape."""
    a = A(x, xdot)
    # Index conventions: da_dx[i, j, k] = ∂A_ij/∂x_k, db_dxdot[i, j] = ∂B_i/∂ẋ_j,
    # d2b[i, j, k] = ∂²B_i/∂ẋ_j∂x_k.
    da_dx = jax.jacfwd(A, argnums=0)(x, xdot)
    da_dxdot = jax.jacfwd(A, argnums=1)(x, xdot)
    db_dx = jax.jacfwd(B, argnums=0)(x, xdot)
    db_dxdot = jax.jacfwd(B, argnums=1)(x, xdot)
    d2b = jax.jacfwd(jax.jacfwd(B, argnums=1), argnums=0)(x, xdot)
    absxd = jnp.abs(xdot)

    out = {}
    out["eq30"] = (a, a.T, jnp.abs(a) + jnp.abs(a.T))

    # t[i, j, k] = ∂A_ik/∂ẋ_j; (31) asks t to be symmetric in (i, j).
    t = jnp.transpose(da_dxdot, (0, 2, 1))
    t_swap = jnp.transpose(t, (1, 0, 2))
    out["eq31"] = (t, t_swap, jnp.abs(t) + jnp.abs(t_swap))

    anti = d2b - jnp.transpose(d2b, (1, 0, 2))
    lhs32 = db_dx - db_dx.T
    rhs32 = 0.5 * jnp.einsum("ijk,k->ij", anti, xdot)
    scale32 = (
        jnp.abs(db_dx)
        + jnp.abs(db_dx.T)
        + 0.5
        * jnp.einsum("ijk,k->ij", jnp.abs(d2b) + jnp.abs(jnp.transpose(d2b, (1, 0, 2))), absxd)
    )
    out["eq32"] = (lhs32, rhs32, scale32)

    lhs33 = db_dxdot + db_dxdot.T
    rhs33 = 2.0 * jnp.einsum("ijk,k->ij", da_dx, xdot)
    scale33 = (
        jnp.abs(db_dxdot)
        + jnp.abs(db_dxdot.T)
        + 2.0 * jnp.einsum("ijk,k->ij", jnp.abs(da_dx), absxd)
    )
    out["eq33"] = (lhs33, rhs33, scale33)
    return out


def check_self_adjoint(
    A: Callable[[Float[Array, " n"], Float[Array, " n"]], Float[Array, "n n"]],
    B: Callable[[Float[Array, " n"], Float[Array, " n"]], Float[Array, " n"]],
    samples: tuple[Float[ArrayLike, "m n"], Float[ArrayLike, "m n"]],
    *,
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> SelfAdjointReport:
    """Check the self-adjointness conditions (paper eqs 30-33) of A(x, ẋ) ẍ + B(x, ẋ) = 0
    (eq 29) at sample states, with exact derivatives from `jax.jacfwd`.

    A condition fails at a sample if some entry has |lhs − rhs| > atol + rtol · scale, where
    scale is the sum of the absolute values of the individual terms of that entry (for (33):
    |∂B_i/∂ẋ_j| + |∂B_j/∂ẋ_i| + 2 Σ_k |∂A_ij/∂x_k| |ẋ_k|). Scaling by the terms, not by the
    residual alone, makes the test independent of units and of the size of the coefficients;
    `atol` only decides entries whose terms all vanish. The defaults suit float64 (derivatives
    are exact, so residuals of a self-adjoint system are rounding error); in float32 use
    rtol ≈ 1e-5.

    The conditions are necessary: passing them at finitely many samples does not prove that a
    Lagrangian exists, but failing at one sample proves that none exists (without multiplier).

    **Arguments:**

    - `A`: `A(x, xdot)` → (n, n) array, the coefficient of ẍ.
    - `B`: `B(x, xdot)` → (n,) array, the remaining terms.
    - `samples`: `(x_samples, xdot_samples)`, two (m, n) arrays of states.
    - `rtol`, `atol`: tolerances, see above.

    **Returns:**

    A `SelfAdjointReport` with the max absolute and relative residual of each condition,
    `.failed` (names such as "eq33"), `.is_self_adjoint` and a readable `str()`.
    """
    xs = jnp.asarray(samples[0])
    xdots = jnp.asarray(samples[1])
    if not jnp.issubdtype(xs.dtype, jnp.inexact):
        xs = xs.astype(jnp.result_type(float))
    if not jnp.issubdtype(xdots.dtype, jnp.inexact):
        xdots = xdots.astype(jnp.result_type(float))
    if xs.ndim != 2 or xs.shape != xdots.shape or xs.shape[0] == 0:
        raise ValueError(
            "check_self_adjoint: samples must be two arrays of equal shape (m, n), m >= 1 "
            f"(got {xs.shape} and {xdots.shape})"
        )
    n = xs.shape[1]
    a_shape = jax.eval_shape(A, xs[0], xdots[0]).shape
    b_shape = jax.eval_shape(B, xs[0], xdots[0]).shape
    if a_shape != (n, n) or b_shape != (n,):
        raise ValueError(
            f"check_self_adjoint: A must return shape ({n}, {n}) and B shape ({n},) "
            f"(got {a_shape} and {b_shape})"
        )

    @jax.jit
    def evaluate(xs, xdots):
        terms = jax.vmap(lambda x, xd: _terms(A, B, x, xd))(xs, xdots)
        stats = {}
        for name, (lhs, rhs, scale) in terms.items():
            diff = jnp.abs(lhs - rhs)
            # diff <= scale by the triangle inequality; where every term vanishes the relative
            # residual is 0, unless the residual itself is not a number.
            safe = jnp.where(scale > 0, scale, 1.0)
            rel = jnp.where(scale > 0, diff / safe, jnp.where(diff == 0, 0.0, jnp.nan))
            # `<=` is False for NaN, so a NaN residual counts as a failure.
            passed = jnp.all(diff <= atol + rtol * scale)
            stats[name] = (jnp.max(diff), jnp.max(rel), passed)
        return stats

    stats = evaluate(xs, xdots)
    conditions = {
        name: ConditionResidual(
            name=name,
            abs_residual=float(np.asarray(stats[name][0])),
            rel_residual=float(np.asarray(stats[name][1])),
            passed=bool(stats[name][2]),
        )
        for name in _CONDITIONS
    }
    return SelfAdjointReport(
        conditions=MappingProxyType(conditions),
        rtol=float(rtol),
        atol=float(atol),
        num_samples=int(xs.shape[0]),
    )
