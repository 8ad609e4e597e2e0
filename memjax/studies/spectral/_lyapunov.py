"""The continuous Lyapunov equation ``A P + P Aᵀ + Q = 0`` and the covariance of a linear
system driven by white noise over a finite horizon from rest.

Stationary covariance. For ``ż = A z + B w`` with white noise ``E w(t) w(s)ᵀ = W δ(t − s)``
and ``A`` stable, the stationary covariance ``P = ∫₀^∞ e^{As} Q e^{Aᵀs} ds``, ``Q = B W Bᵀ``,
is the solution of the Lyapunov equation. It is solved directly (no iteration):

- ``"eig"`` (default): Bartels-Stewart in the eigenbasis. With ``A = V Λ V⁻¹`` and
  ``Q̃ = V⁻¹ Q V⁻ᴴ`` the equation decouples into ``(λ_i + λ̄_j) P̃_ij = −Q̃_ij``, and
  ``P = V P̃ Vᴴ``: one eigendecomposition and four matrix products, batched under ``vmap``. It
  needs a diagonalisable ``A`` with a well-conditioned eigenvector matrix (mechanical systems
  with distinct modes are; :func:`lyapunov_residual` says how well it went).
- ``"kronecker"``: the vectorised form ``(I ⊗ A + A ⊗ I) vec P = −vec Q``, one LU solve of
  size ``n²``: robust for any ``A`` without ``λ_i + λ_j = 0``, and cheap for ``n`` up to about 30.

Derivatives by the implicit rule, not through the decomposition: differentiating the equation
gives ``A dP + dP Aᵀ + (dA P + P dAᵀ + dQ) = 0``, the same Lyapunov equation with another
right-hand side, solved with the factorisation of the primal. The map ``dQ → dP`` is linear;
its transpose (reverse mode) is the Lyapunov solve with ``Aᵀ``, which JAX derives from it.

Finite horizon from rest. The covariance at ``t`` of a state started at rest is the Gramian
``G(t) = ∫₀ᵗ e^{As} Q e^{Aᵀs} ds`` (``Ġ = A G + G Aᵀ + Q``, ``G(0) = 0``). Its time average
over ``[0, T]`` needs ``S(T) = ∫₀ᵀ G dt = ∫₀ᵀ (T − s) e^{As} Q e^{Aᵀs} ds``. Both come from
the moments ``M₀(t) = ∫₀ᵗ e^{As} Q e^{Aᵀs} ds`` and ``M₁(t) = ∫₀ᵗ s e^{As} Q e^{Aᵀs} ds``:
``G = M₀``, ``S = T M₀ − M₁``. On a short interval ``h = T / 2^k`` they are Taylor series
in the Lyapunov operator ``L(X) = A X + X Aᵀ`` (``e^{As} Q e^{Aᵀs} = Σ_j s^j/j! L^j(Q)``, so
``M₀(h) = Σ_j h^{j+1}/(j+1)! L^j(Q)`` and ``M₁(h) = Σ_j h^{j+2} (j+1)/(j+2)! L^j(Q)``; the
terms of a symmetric ``Q`` stay symmetric, so each is one matrix product), and ``Φ(h) − I`` is
the Taylor series of ``e^{Ah} − I``. Then ``k`` exact doublings ``M₀(2t) = M₀ + Φ M₀ Φᵀ``,
``M₁(2t) = M₁ + Φ (M₁ + t M₀) Φᵀ``, ``Φ = e^{At}``, ``Φ(2t) = Φ²``, carry them to ``T``. A
second matrix ``Q₀`` (the ``z₀ z₀ᵀ`` of a deterministic start) rides along the same doublings.
All of it runs in balanced coordinates ``z̃ = D⁻¹ z`` (:func:`balance_scaling`, ``D`` diagonal
powers of two, so the similarity is exact): for states of different units, ``‖D⁻¹ A D‖`` is
orders of magnitude below ``‖A‖``, and the first interval may be that much longer.
Only forward exponentials appear, and the doublings need neither stability nor invertibility of
``A``: the finite-horizon covariance exists for unstable and marginal systems too. It is
differentiable in both modes (polynomials and products; no iteration). The doublings carry their
own tangent rule, the derivative of each doubling, ``dM(2t) = dM + Φ dY Φᵀ + dΦ Y Φᵀ +
Φ Y dΦᵀ`` and ``dΦ(2t) = dΦ Φ + Φ dΦ`` (``Y`` the bracket above), with the tangent the left
factor of every product and the stored factors (``Φᵀ − I``, ``Y Φᵀ``) on the right: the
transpose JAX derives from it for reverse mode is again products with stored factors on the
right, and it stores ``Φᵀ − I`` and one matrix per moment at each doubling.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero
from jaxtyping import Array, Float

from memjax.engine.internal import is_concrete

#: Direct methods of :func:`solve_lyapunov`.
METHODS = ("eig", "kronecker")


def check_square(name: str, a) -> None:
    """Raise `ValueError` unless `a` is a (batch of) square matrices."""
    shape = np.shape(a)
    if len(shape) < 2 or shape[-1] != shape[-2]:
        raise ValueError(f"{name} must be a square matrix (shape (..., n, n); got {shape})")


def _eig_solve(vals, vecs, inv, q):
    """``P`` with ``A P + P Aᵀ + Q = 0`` from ``A = V Λ V⁻¹`` (linear in `q`)."""
    qt = inv @ q.astype(vecs.dtype) @ jnp.conj(inv).T
    pt = -qt / (vals[:, None] + jnp.conj(vals)[None, :])
    return (vecs @ pt @ jnp.conj(vecs).T).real


def _kron_solve(a, q):
    n = a.shape[-1]
    eye = jnp.eye(n, dtype=a.dtype)
    op = jnp.kron(eye, a) + jnp.kron(a, eye)
    # Row-major vec: vec(A P) = (A ⊗ I) vec P, vec(P Aᵀ) = (I ⊗ A) vec P.
    return jnp.linalg.solve(op, -q.reshape(-1)).reshape(n, n)


def _factor(a, method):
    if method == "eig":
        vals, vecs = jnp.linalg.eig(a)
        return vals, vecs, jnp.linalg.inv(vecs)
    return (a,)


def _apply(factors, q, method):
    if method == "eig":
        return _eig_solve(*factors, q)
    return _kron_solve(factors[0], q)


@functools.partial(jax.custom_jvp, nondiff_argnums=(2,))
def _lyap(a, q, method):
    return _apply(_factor(a, method), q, method)


@_lyap.defjvp
def _lyap_jvp(method, primals, tangents):
    a, q = primals
    da, dq = tangents
    factors = jax.tree.map(jax.lax.stop_gradient, _factor(a, method))
    p = _apply(factors, q, method)
    rhs = da @ p + p @ da.T + dq
    return p, _apply(factors, rhs, method)


def solve_lyapunov(a: Float[Array, "... n n"], q: Float[Array, "... n n"], *,
                   method: str = "eig") -> Float[Array, "... n n"]:
    """``P`` with ``A P + P Aᵀ + Q = 0`` (the stationary covariance for ``Q = B W Bᵀ``).

    **Arguments:**

    - `a`: ``A``, shape ``(..., n, n)``; leading axes are a batch.
    - `q`: ``Q``, shape ``(..., n, n)`` (symmetric for a covariance).
    - `method`: ``"eig"`` or ``"kronecker"`` (see the module docstring).

    **Returns:**

    ``P`` (real), shape of `q`. Differentiable in `a` and `q` by the implicit rule (module
    docstring). Where ``λ_i + λ_j = 0`` for eigenvalues of ``A`` there is no unique solution;
    the result is then not finite. Whether ``P`` is a covariance (``A`` stable) is the
    business of :func:`memjax.studies.spectral.stationary_covariance`, which says so by a
    status.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS} (got {method!r})")
    check_square("a", a)
    check_square("q", q)
    if np.shape(q)[-1] != np.shape(a)[-1]:
        raise ValueError(f"q must have the size of a ({np.shape(a)[-1]}; got shape "
                         f"{np.shape(q)})")
    return _solve_batch(jnp.asarray(a, float), jnp.asarray(q, float), method)


@functools.partial(jax.jit, static_argnums=(2,))
def _solve_batch(a, q, method):
    batch = jnp.broadcast_shapes(a.shape[:-2], q.shape[:-2])
    a = jnp.broadcast_to(a, batch + a.shape[-2:])
    q = jnp.broadcast_to(q, batch + q.shape[-2:])
    fn = lambda a_, q_: _lyap(a_, q_, method)  # noqa: E731
    for _ in batch:
        fn = jax.vmap(fn)
    return fn(a, q)


def lyapunov_residual(a, q, p) -> Float[Array, ...]:
    """``‖A P + P Aᵀ + Q‖ / (2 ‖A‖ ‖P‖ + ‖Q‖)`` (Frobenius): the relative residual of a
    solution, about the unit round-off for a well-conditioned solve."""
    r = a @ p + p @ jnp.swapaxes(a, -1, -2) + q

    def norm(m):
        return jnp.sqrt(jnp.sum(m**2, axis=(-2, -1)))

    return norm(r) / (2 * norm(a) * norm(p) + norm(q))


#: Order of the Taylor polynomials of the first interval (module docstring).
TAYLOR_ORDER = 8


def _taylor_expm1(m, order=TAYLOR_ORDER):
    """``exp(m) − I`` by its Taylor polynomial (Horner form), for ``‖m‖`` well below one: there
    the truncation error ``‖m‖^(order+1)/(order+1)!`` is below the round-off, with no scaling
    and squaring (the doublings of :func:`horizon_gramians` do that part). Kept without the
    identity so that the small increment of a short interval does not drown in round-off."""
    eye = jnp.eye(m.shape[-1], dtype=m.dtype)
    e = eye
    for k in range(order, 1, -1):
        e = eye + (m @ e) / k
    return m @ e


def _sym(x):
    return 0.5 * (x + x.T)


def _moments(a, q, h, order=TAYLOR_ORDER):
    """``(M₀(h), M₁(h))`` of a symmetric ``Q`` on a short interval, by the series
    ``e^{As} Q e^{Aᵀs} = Σ_k s^k/k! L^k(Q)`` of the Lyapunov operator ``L(X) = A X + X Aᵀ``
    (module docstring): with ``T_k = h^k/k! L^k(Q)``, ``M₀ = h Σ T_k/(k+1)`` and
    ``M₁ = h² Σ T_k/(k+2)``. ``‖L‖ h ≤ 2 ‖A‖ h``; the terms stay symmetric, so ``L`` is one
    product, ``A X + (A X)ᵀ``."""
    term, m0, m1 = q, q, 0.5 * q
    for k in range(1, order + 1):
        ax = a @ term
        term = (h / k) * (ax + ax.T)
        m0 = m0 + term / (k + 1)
        m1 = m1 + term / (k + 2)
    return h * m0, h * h * m1


def _double(e, x, span):
    """One doubling (module docstring) of ``e = Φ − I`` and the stacked moments
    ``x = (M₁, M₀[, M₀⁽⁰⁾])`` at ``t = span``: ``(e(2t), x(2t), Y, E Y)`` with ``Y = (M₁ + t M₀,
    M₀[, M₀⁽⁰⁾])``, so that ``x(2t) = x + Φ Y Φᵀ`` (formed without ``Φ``:
    ``Φ Y Φᵀ = Y + E Y + (E Y)ᵀ + E Y Eᵀ``)."""
    y = (x[0] + span * x[1],) + x[1:]
    ey = tuple(e @ yk for yk in y)
    x = tuple(xk + (yk + eyk + eyk.T + eyk @ e.T) for xk, yk, eyk in zip(x, y, ey))
    return 2.0 * e + e @ e, x, y, ey


@functools.partial(jax.custom_jvp, nondiff_argnums=(3,))
def _doublings(e, x, h, doublings):
    """``(e(T), x(T))`` from ``(e(h), x(h))`` by `doublings` doublings (:func:`_double`)."""
    def double(carry, _):
        e, x, span = carry
        e, x, _, _ = _double(e, x, span)
        return (e, x, 2.0 * span), None

    (e, x, _), _ = jax.lax.scan(double, (e, x, h), None, length=doublings)
    return e, x


def _doublings_jvp(doublings, primals, tangents):
    """Tangent of :func:`_doublings`: the derivative of each doubling,
    ``dx(2t) = dx + Φ dY Φᵀ + dE R + (dE R)ᵀ`` with ``R = Y Φᵀ``, ``dE(2t) = dE Φ + Φ dE`` (and
    ``dY`` with ``dt · M₀`` where `h` has a tangent), for symmetric ``x`` and ``dx``. Written with
    the tangent as the left factor of every product, against the stored ``Eᵀ`` and ``R``: that
    way the transpose JAX derives for reverse mode is again products with stored factors on the
    right, and symmetric tangents let ``Φ dY = dY + (dY Eᵀ)ᵀ`` stand for the product with ``Φ``
    on the left."""
    e, x, h = primals
    de, dx, dh = tangents
    with_h = not isinstance(dh, SymbolicZero)
    n, slots = e.shape[-1], len(x)
    de = jnp.zeros_like(e) if isinstance(de, SymbolicZero) else de
    dx = jnp.stack([jnp.zeros_like(xk) if isinstance(dk, SymbolicZero) else dk
                    for xk, dk in zip(x, dx)])

    def double(carry, _):
        e, x, span = carry
        e2, x2, y, ey = _double(e, x, span)
        r = jnp.concatenate([yk + eyk.T for yk, eyk in zip(y, ey)], axis=1)  # (R_k) side by side
        return (e2, x2, 2.0 * span), (e.T, r) + ((x[1],) if with_h else ())

    (e_t, x_t, _), stored = jax.lax.scan(double, (e, x, h), None, length=doublings)
    spans = h * 2.0 ** jnp.arange(doublings)

    def tangent(carry, level):
        de, dx, dspan = carry if with_h else (*carry, None)
        et, r, *m0 = level[:-1]
        span = level[-1]
        shift = span * dx[1] + (dspan * m0[0] if with_h else 0.0)
        dy = dx.at[0].add(shift)
        dz = dy + jnp.swapaxes(jnp.einsum("kij,jl->kil", dy, et), -1, -2)  # Φ dY
        der = jnp.swapaxes((de @ r).reshape(n, slots, n), 0, 1)  # dE R_k
        dx = dx + dz + jnp.einsum("kij,jl->kil", dz, et) + der + jnp.swapaxes(der, -1, -2)
        de = 2.0 * de + jnp.einsum("ij,lj->il", de, et) + jnp.einsum("ji,jl->il", et, de)
        return ((de, dx, 2.0 * dspan) if with_h else (de, dx)), None

    carry, _ = jax.lax.scan(tangent, (de, dx, dh) if with_h else (de, dx), stored + (spans,))
    return (e_t, x_t), (carry[0], tuple(carry[1]))


_doublings.defjvp(_doublings_jvp, symbolic_zeros=True)


#: Sweeps of :func:`balance_scaling`.
BALANCE_SWEEPS = 4
#: Bound on ``‖Ã h‖₁`` of the first interval under which its order-:data:`TAYLOR_ORDER`
#: series are accurate to round-off (:func:`horizon_gramians`).
SERIES_BOUND = 0.05


def balance_scaling(a: Float[Array, "... n n"], *, sweeps: int = BALANCE_SWEEPS
                    ) -> Float[Array, "... n"]:
    """Powers of two ``d`` such that ``Ã = D⁻¹ A D``, ``D = diag(d)``, has rows and columns of
    like size, and so a far smaller norm where the states have different units (the shimmy
    model's ``‖A‖₁``: 4.2·10⁴ /s before, 448 /s after). Damped simultaneous equilibration (every
    ``d_i`` moves by the power of two nearest ``(r_i / c_i)^{1/4}``, ``r_i`` and ``c_i`` the
    1-norms of the off-diagonal row and column of ``Ã``): vectorised, unlike the sweep row by
    row of LAPACK's ``gebal``, and within a factor of about 1.5 of its norm. Powers of two make
    the similarity exact in floating point. Not differentiated (constant under autodiff): any
    fixed ``D`` gives the same Gramians exactly."""
    m = jax.lax.stop_gradient(jnp.abs(jnp.asarray(a, float)))
    n = m.shape[-1]
    m = m * (1.0 - jnp.eye(n, dtype=m.dtype))
    e = jnp.zeros(m.shape[:-1], jnp.int32)

    def power(e):  # 2^e exactly (jnp.exp2 need not be exact)
        return jnp.ldexp(jnp.ones(e.shape, m.dtype), e)

    for _ in range(sweeps):
        d = power(e)
        scaled = m * d[..., None, :] / d[..., :, None]
        c, r = jnp.sum(scaled, axis=-2), jnp.sum(scaled, axis=-1)
        ok = (c > 0) & (r > 0)
        step = jnp.round(0.25 * jnp.log2(jnp.where(ok, r, 1.0) / jnp.where(ok, c, 1.0)))
        e = e + jnp.where(ok, step, 0.0).astype(jnp.int32)
    return power(e)


def series_norm(a: Float[Array, "... n n"], horizon, doublings: int, *,
                balance: bool = True) -> Float[Array, ...]:
    """``‖Ã‖₁ T / 2^k``: the norm of the first interval's ``Ã h`` in :func:`horizon_gramians`
    (``Ã`` the balanced ``A`` with `balance`), whose series are accurate to round-off while it is
    at most :data:`SERIES_BOUND`. Traceable: a compiled caller can check it."""
    a = jnp.asarray(a, float)
    if balance:
        d = balance_scaling(a)
        a = a * d[..., None, :] / d[..., :, None]
    norm = jnp.max(jnp.sum(jnp.abs(a), axis=-2), axis=-1)
    return norm * jnp.asarray(horizon, float) / 2.0**doublings


def horizon_doublings(a: Float[Array, "... n n"], horizon, *, balance: bool = True,
                      bound: float = SERIES_BOUND) -> int:
    """The fewest doublings of :func:`horizon_gramians` for a concrete `a` (the largest over a
    batch) and `horizon`: the smallest ``k ≥ 0`` with :func:`series_norm` ``≤ bound``."""
    if not is_concrete(a) or not is_concrete(horizon):
        raise ValueError("horizon_doublings needs concrete a and horizon (it returns the static "
                         "doublings of horizon_gramians)")
    top = float(np.max(np.asarray(series_norm(a, horizon, 0, balance=balance))))
    if not np.isfinite(top):
        raise ValueError("a must be finite")
    return max(0, int(np.ceil(np.log2(top / bound)))) if top > 0 else 0


def _horizon(a, q, t, doublings, q0=None, balance=True):
    """``(M₀(T), S(T), Φ(T), M₀⁽⁰⁾(T))`` for symmetric `q` and `q0` (the last ``None``
    without `q0`), all from one sequence of doublings, in the coordinates ``z̃ = D⁻¹ z`` of
    :func:`balance_scaling` with `balance` (``Ã = D⁻¹ A D``, ``Q̃ = D⁻¹ Q D⁻¹``; back by
    ``G = D G̃ D``, ``Φ = D Φ̃ D⁻¹``)."""
    if balance:
        d = balance_scaling(a)
        inner, outer = 1.0 / (d[:, None] * d[None, :]), d[:, None] * d[None, :]
        a = a * d[None, :] / d[:, None]
        q = q * inner
        q0 = None if q0 is None else q0 * inner
    h = t / 2.0**doublings
    step = _taylor_expm1(a * h)
    m0, m1 = _moments(a, q, h)
    x = (m1, m0) if q0 is None else (m1, m0, _moments(a, q0, h)[0])
    step, x = _doublings(step, x, h, doublings)
    m1, m0 = x[0], x[1]
    out = (m0, t * m0 - m1, jnp.eye(a.shape[-1], dtype=a.dtype) + step,
           x[2] if q0 is not None else None)
    if not balance:
        return out
    g, s, phi, g0 = out
    return (g * outer, s * outer, phi * d[:, None] / d[None, :],
            None if g0 is None else g0 * outer)


def horizon_gramians(a: Float[Array, "... n n"], q: Float[Array, "... n n"], horizon, *,
                     doublings: int = 24, q0=None, balance: bool = True):
    """The covariance ``G(T)`` at the horizon ``T`` of ``ż = A z + B w`` started at rest, and
    ``S(T) = ∫₀ᵀ G(t) dt`` (so ``S/T`` is the time-averaged covariance over ``[0, T]``).

    **Arguments:**

    - `a`, `q`: ``A`` and ``Q = B W Bᵀ``, shapes ``(..., n, n)``; ``Q`` symmetric (a concrete
      `q` that is not raises; of a traced one the symmetric part is used).
    - `horizon`: ``T`` [s], > 0 (may be traced).
    - `doublings`: ``k``, the first interval is ``h = T / 2^k`` (module docstring). Its
      exponential and moments are Taylor polynomials of order :data:`TAYLOR_ORDER`, accurate
      to round-off while ``‖Ã‖₁ h ≤`` :data:`SERIES_BOUND` ``= 0.05`` (truncation
      ``0.1⁹/9! ≈ 3e-15`` for the moments, whose operator has twice the norm of ``A``;
      :func:`series_norm` computes it): the default 24 covers ``‖Ã‖₁ T`` up to about 8·10⁵,
      and :func:`horizon_doublings` gives the fewest that suffice for a given ``A``.
    - `balance`: work in the coordinates of :func:`balance_scaling` (default): ``Ã = D⁻¹ A D``
      instead of ``A``, exact, and for states of different units a norm smaller by orders of
      magnitude, so fewer doublings suffice.
    - `q0`: optional second symmetric matrix (for instance ``z₀ z₀ᵀ`` of a deterministic start
      ``z₀``): its Gramian ``G₀(T) = ∫₀ᵀ e^{As} Q₀ e^{Aᵀs} ds`` is carried through the same
      doublings, at a fraction of a second call's cost.

    **Returns:**

    ``(G(T), S(T), Φ(T))``, each of the shape of `q`, with the transition matrix
    ``Φ(T) = e^{AT}``; with `q0`, ``(G(T), S(T), Φ(T), G₀(T))``. ``A`` need not be stable.
    """
    check_square("a", a)
    check_square("q", q)
    _check_symmetric("q", q)
    if q0 is not None:
        check_square("q0", q0)
        _check_symmetric("q0", q0)
    if not (isinstance(doublings, int) and 0 <= doublings <= 60):
        raise ValueError(f"doublings must be an integer in 0..60 (got {doublings!r})")
    t = jnp.asarray(horizon, float)
    if is_concrete(t) and not np.all(np.isfinite(np.asarray(t)) & (np.asarray(t) > 0)):
        raise ValueError(f"horizon must be finite and > 0 [s] (got {np.asarray(t).tolist()})")
    out = _horizon_batch(jnp.asarray(a, float), jnp.asarray(q, float), t, doublings,
                         None if q0 is None else jnp.asarray(q0, float), bool(balance))
    return out if q0 is not None else out[:3]


def _check_symmetric(name, q):
    if is_concrete(q):
        x = np.asarray(q, float)
        scale = np.max(np.abs(x), initial=0.0)
        if np.max(np.abs(x - np.swapaxes(x, -1, -2)), initial=0.0) > 1e-10 * scale:
            raise ValueError(f"{name} must be symmetric (a covariance intensity B W Bᵀ)")


@functools.partial(jax.jit, static_argnums=(3, 5))
def _horizon_batch(a, q, t, doublings, q0, balance):
    shapes = [a.shape[:-2], q.shape[:-2], t.shape] + ([] if q0 is None else [q0.shape[:-2]])
    batch = jnp.broadcast_shapes(*shapes)
    a = jnp.broadcast_to(a, batch + a.shape[-2:])
    q = jnp.broadcast_to(q, batch + q.shape[-2:])
    t = jnp.broadcast_to(t, batch)
    if q0 is None:
        fn = lambda a_, q_, t_: _horizon(a_, _sym(q_), t_, doublings,  # noqa: E731
                                         balance=balance)[:3]
        args = (a, q, t)
    else:
        q0 = jnp.broadcast_to(q0, batch + q0.shape[-2:])
        fn = lambda a_, q_, t_, p_: _horizon(a_, _sym(q_), t_, doublings,  # noqa: E731
                                             _sym(p_), balance)
        args = (a, q, t, q0)
    for _ in batch:
        fn = jax.vmap(fn)
    return fn(*args)
