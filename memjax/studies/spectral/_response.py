"""Responses of a :class:`StateSpace` to random inputs: frequency response, output PSDs, the
exact stationary covariance and the finite-horizon mean square from rest.

Conventions. ``H(iω) = C (iω I − A)⁻¹ B + D`` for ω in rad/s. A white-noise input ``w`` has
intensity ``W``: ``E w(t) w(s)ᵀ = W δ(t − s)``, i.e. the two-sided PSD ``W / (2π)`` per rad/s.
An output PSD is ``S_y(ω) = H(iω) S_u(ω) H(iω)ᴴ`` for any input PSD ``S_u`` (per rad/s or per
Hz, whichever ``S_u`` is). For a white input the output variance is ``C P Cᵀ`` with
``A P + P Aᵀ + B W Bᵀ = 0`` (:func:`stationary_covariance`), which equals
``∫ S_y dω`` over all ω with ``S_u = W/(2π)``.
"""

from __future__ import annotations

import enum

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Complex, Float, Int

from memjax.engine.internal import is_concrete

from ._lyapunov import horizon_gramians, lyapunov_residual, solve_lyapunov
from ._statespace import StateSpace


class SpectralStatus(enum.IntEnum):
    """Whether a stationary response exists.

    - ``STABLE`` (0): every eigenvalue of ``A`` has a negative real part: the stationary
      covariance exists and is the value returned.
    - ``UNSTABLE`` (1): an eigenvalue has a positive real part (e.g. the steering modes above
      the critical speed): no stationary response; the covariance is NaN.
    - ``MARGINAL`` (2): an eigenvalue on the imaginary axis to within the tolerance (a neutral
      coordinate an output reads, an undamped mode): no stationary response either; NaN.
    """

    STABLE = 0
    UNSTABLE = 1
    MARGINAL = 2


#: Messages of :class:`SpectralStatus`, indexed by its value.
STATUS_MESSAGES = ("stable: stationary response exists",
                   "unstable: an eigenvalue of A has a positive real part, no stationary "
                   "response",
                   "marginal: an eigenvalue of A on the imaginary axis, no stationary response")


def _check_frequencies(omega):
    w = jnp.asarray(omega, float)
    if w.ndim != 1:
        raise ValueError(f"omega must be a 1-d grid of frequencies [rad/s] (got shape "
                         f"{w.shape})")
    if is_concrete(w) and not np.all(np.isfinite(np.asarray(w)) & (np.asarray(w) >= 0)):
        raise ValueError("omega must be finite and >= 0 [rad/s] (negative frequencies are the "
                         "complex conjugates of the positive ones)")
    return w


def frequency_response(ss: StateSpace, omega) -> Complex[Array, "... F q p"]:
    """``H(iω) = C (iω I − A)⁻¹ B + D`` on a grid of frequencies.

    **Arguments:**

    - `ss`: a :class:`StateSpace` (may be batched).
    - `omega`: frequencies ω [rad/s], ``(F,)``, each >= 0.

    **Returns:**

    ``H``, complex, shape ``(..., F, q, p)``: output ``i`` per unit input ``j``.
    """
    w = _check_frequencies(omega)
    n = ss.n_states
    eye = jnp.eye(n, dtype=complex)
    a = ss.A[..., None, :, :].astype(complex)
    b = jnp.broadcast_to(ss.B[..., None, :, :], a.shape[:-2] + ss.B.shape[-2:])
    resolvent = 1j * w[:, None, None] * eye - a
    x = jnp.linalg.solve(resolvent, b.astype(complex))
    return ss.C[..., None, :, :] @ x + ss.D[..., None, :, :]


def output_psd(ss: StateSpace, omega, input_psd, *, full: bool = False):
    """Output PSDs ``S_y(ω) = H S_u Hᴴ`` for an input PSD ``S_u``.

    **Arguments:**

    - `ss`, `omega`: as :func:`frequency_response`.
    - `input_psd`: ``S_u``: a scalar (the same white spectrum on every input, uncorrelated),
      ``(p,)`` (one per input, uncorrelated), ``(p, p)`` (a constant cross-spectral matrix)
      or ``(F, p, p)`` (one per frequency).
    - `full`: return the cross-spectral matrix ``(..., F, q, q)`` instead of the auto-spectra.

    **Returns:**

    Auto-PSDs ``(..., F, q)`` (real), or the full matrix if `full`.
    """
    h = frequency_response(ss, omega)
    p = ss.B.shape[-1]
    s = jnp.asarray(input_psd)
    if s.ndim == 0:
        s = s * jnp.eye(p)
    elif s.ndim == 1:
        if s.shape != (p,):
            raise ValueError(f"input_psd of shape (p,) must have p = {p} entries (got "
                             f"{s.shape})")
        s = jnp.diag(s)
    if s.shape[-2:] != (p, p) or s.ndim > 3 or (s.ndim == 3 and s.shape[0] != h.shape[-3]):
        raise ValueError(f"input_psd must be a scalar, ({p},), ({p}, {p}) or "
                         f"({h.shape[-3]}, {p}, {p}) (got {s.shape})")
    sy = h @ s.astype(complex) @ jnp.conj(jnp.swapaxes(h, -1, -2))
    return sy if full else jnp.diagonal(sy, axis1=-2, axis2=-1).real


class Covariance(eqx.Module):
    """Second moments of a linear system's state and outputs under white noise.

    **Fields:**

    - `state`: state covariance ``P``, ``(..., n, n)``.
    - `output`: output covariance ``C P Cᵀ``, ``(..., q, q)``.
    - `status`: :class:`SpectralStatus` codes, ``(...)`` (always ``STABLE`` for a finite
      horizon, which exists for any ``A``).
    - `residual`: relative residual of the Lyapunov solve (:func:`lyapunov_residual`); zero
      for a finite horizon.
    - `output_names`: labels of the outputs.
    """

    state: Float[Array, "... n n"]
    output: Float[Array, "... q q"]
    status: Int[Array, ...]
    residual: Float[Array, ...]
    output_names: tuple[str, ...] = eqx.field(static=True)

    @property
    def rms(self) -> Float[Array, "... q"]:
        """Root mean square of each output, ``√diag(C P Cᵀ)``."""
        return jnp.sqrt(jnp.diagonal(self.output, axis1=-2, axis2=-1))

    def rms_dict(self) -> dict:
        """``{output name: RMS}``."""
        r = self.rms
        return {k: r[..., i] for i, k in enumerate(self.output_names)}


def _white(ss: StateSpace, intensity):
    p = ss.B.shape[-1]
    w = jnp.asarray(intensity, float)
    if w.ndim == 0:
        w = w * jnp.eye(p)
    elif w.ndim == 1:
        w = jnp.diag(w)
    if w.shape[-2:] != (p, p):
        raise ValueError(f"intensity must be a scalar, ({p},) or ({p}, {p}) (got {w.shape})")
    if is_concrete(w) and not np.all(np.diagonal(np.asarray(w), axis1=-2, axis2=-1) >= 0):
        raise ValueError("intensity must have non-negative diagonal (a noise intensity)")
    return w


def _output_cov(ss, p_state, w):
    """``C P Cᵀ``; an output with white-noise feedthrough (``D W Dᵀ`` ≠ 0 on its diagonal) has
    infinite variance."""
    c = ss.C
    out = c @ p_state @ jnp.swapaxes(c, -1, -2)
    feed = jnp.diagonal(ss.D @ w @ jnp.swapaxes(ss.D, -1, -2), axis1=-2, axis2=-1)
    return jnp.where(jnp.eye(out.shape[-1], dtype=bool) & (feed[..., None, :] > 0), jnp.inf,
                     out)


def stability_status(a, *, tol: float = 1e-9) -> Int[Array, ...]:
    """:class:`SpectralStatus` of ``A``: the largest real part of its eigenvalues against
    ``tol · max |λ|``."""
    lam = jnp.linalg.eigvals(a)
    top = jnp.max(lam.real, axis=-1)
    scale = jnp.maximum(jnp.max(jnp.abs(lam), axis=-1), 1e-300)
    return jnp.where(top > tol * scale, SpectralStatus.UNSTABLE,
                     jnp.where(top >= -tol * scale, SpectralStatus.MARGINAL,
                               SpectralStatus.STABLE)).astype(jnp.int32)


@eqx.filter_jit
def stationary_covariance(ss: StateSpace, intensity=1.0, *, method: str = "eig",
                          tol: float = 1e-9) -> Covariance:
    """The exact stationary covariance under white noise of intensity ``W`` (module
    docstring): ``A P + P Aᵀ + B W Bᵀ = 0`` and ``C P Cᵀ``.

    **Arguments:**

    - `ss`: a :class:`StateSpace` (may be batched).
    - `intensity`: ``W``: a scalar, ``(p,)`` (uncorrelated inputs) or ``(p, p)``.
    - `method`: of :func:`~memjax.studies.spectral.solve_lyapunov`.
    - `tol`: of :func:`stability_status`.

    **Returns:**

    A :class:`Covariance`; where ``A`` is not stable its status says so and its values are
    NaN. Differentiable (implicit rule of the Lyapunov solve).
    """
    w = _white(ss, intensity)
    q = ss.B @ w @ jnp.swapaxes(ss.B, -1, -2)
    status = stability_status(ss.A, tol=tol)
    p_state = solve_lyapunov(ss.A, q, method=method)
    ok = (status == SpectralStatus.STABLE)[..., None, None]
    p_state = jnp.where(ok, p_state, jnp.nan)
    residual = lyapunov_residual(ss.A, q, p_state)
    return Covariance(state=p_state, output=_output_cov(ss, p_state, w), status=status,
                      residual=residual, output_names=ss.output_names)


@eqx.filter_jit
def horizon_covariance(ss: StateSpace, intensity=1.0, horizon=10.0, *, initial_state=None,
                       average: bool = True, doublings: int = 24) -> Covariance:
    """Second moments over a finite horizon from rest (or from a known initial state).

    With ``z(0) = z₀`` (default 0) and white noise from ``t = 0``, ``E z zᵀ(t) = G(t) +
    m(t) m(t)ᵀ`` with ``m = e^{At} z₀``. With `average` (default) the result is the time average
    over ``[0, T]``, ``(S(T) + ∫₀ᵀ m mᵀ dt) / T`` (what a time-domain RMS over a run of length
    ``T`` estimates); otherwise the moment at ``t = T``. Exists for any ``A``.

    **Arguments:**

    - `ss`, `intensity`: as :func:`stationary_covariance`.
    - `horizon`: ``T`` [s], > 0.
    - `initial_state`: ``z₀``, ``(n,)`` (the deterministic start of a time-domain run).
    - `average`: time average over ``[0, T]`` (True) or the value at ``T``.
    - `doublings`: of :func:`~memjax.studies.spectral.horizon_gramians`.

    **Returns:**

    A :class:`Covariance` (status ``STABLE``: the moments exist; the status of ``A`` is
    :func:`stability_status`).
    """
    w = _white(ss, intensity)
    q = ss.B @ w @ jnp.swapaxes(ss.B, -1, -2)
    t = jnp.asarray(horizon, float)
    z0 = None if initial_state is None else jnp.asarray(initial_state, float)
    if z0 is not None and z0.shape[-1:] != (ss.n_states,):
        raise ValueError(f"initial_state must have {ss.n_states} entries, one per state "
                         f"(got shape {z0.shape})")
    if z0 is not None and average:
        q0 = z0[..., :, None] * z0[..., None, :]
        g, s, phi, g0 = horizon_gramians(ss.A, q, t, doublings=doublings, q0=q0)
    else:
        g, s, phi = horizon_gramians(ss.A, q, t, doublings=doublings)
    moment = s / t[..., None, None] if average else g
    if z0 is not None:
        if average:
            moment = moment + g0 / t[..., None, None]
        else:
            m = (phi @ z0[..., :, None])[..., 0]
            moment = moment + m[..., :, None] * m[..., None, :]
    zero = jnp.zeros(moment.shape[:-2])
    return Covariance(state=moment, output=_output_cov(ss, moment, w),
                      status=zero.astype(jnp.int32), residual=zero,
                      output_names=ss.output_names)

