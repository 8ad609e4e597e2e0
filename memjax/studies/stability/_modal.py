"""Modal analysis of a linearisation: eigenvalues, natural frequencies, damping ratios and
mode shapes labelled by the model's coordinates."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Complex, Float

from ._linearize import Linearization


class Modes(eqx.Module):
    """Eigen-decomposition of a :class:`Linearization`, sorted by natural frequency.

    **Fields:**

    - `eigenvalues`: ``λ_k`` [1/s], complex, shape ``(k,)``; both members of a complex pair.
    - `natural_frequency`: ``|λ_k|/2π`` [Hz].
    - `damped_frequency`: ``|Im λ_k|/2π`` [Hz].
    - `damping_ratio`: ``−Re λ_k/|λ_k|`` (1 for a decaying real mode, negative when unstable;
      0 for ``λ = 0``).
    - `shapes`: coordinate amplitudes of each mode, shape ``(n, k)``, complex, scaled to a
      largest entry of 1 (real and positive). For ``λ ≠ 0`` taken from the velocity part,
      ``x̂ = v̂/λ``, which exists for every coordinate even when a neutral position was removed.
    - `shares`: kinetic-energy share of each coordinate in each mode,
      ``M_jj |v̂_j|² / Σ_i M_ii |v̂_i|²`` (diagonal of the mass matrix; the units cancel, so
      angles and displacements compare), shape ``(n, k)``.
    """

    eigenvalues: Complex[Array, "... k"]
    natural_frequency: Float[Array, "... k"]
    damped_frequency: Float[Array, "... k"]
    damping_ratio: Float[Array, "... k"]
    shapes: Complex[Array, "... n k"]
    shares: Float[Array, "... n k"]


def modal_analysis(lin: Linearization) -> Modes:
    """Eigenvalues and mode shapes of ``A`` (``jnp.linalg.eig``; CPU). Works under ``vmap``;
    the eigenvalues are differentiable (``jax.grad``/``jax.jvp``), the shapes are not.

    **Arguments:**

    - `lin`: a :class:`Linearization`, usually :meth:`Linearization.reduced` so that the
      structural zeros are gone.

    **Returns:**

    :class:`Modes`, sorted by natural frequency (ties: by imaginary part).
    """
    n = lin.n_dof
    # JAX differentiates a non-symmetric eigenvector only on request and under assumptions it
    # cannot check; the eigenvalues alone need no such assumption. So decompose A with its
    # derivative cut and put the eigenvalue derivative back by first-order perturbation theory,
    # dλ_k = (V⁻¹ dA V)_kk (exact for a simple eigenvalue; the rows of V⁻¹ are the left
    # eigenvectors). Value unchanged; shapes and shares are not differentiated.
    a0 = jax.lax.stop_gradient(lin.matrix)
    lam, vec = jnp.linalg.eig(a0)
    da = (lin.matrix - a0).astype(vec.dtype)
    lam = lam + jnp.einsum("ki,ij,jk->k", jnp.linalg.inv(vec), da, vec)
    nat = jnp.abs(lam)
    order = jnp.lexsort((lam.imag, jnp.round(nat, 9)))
    lam, vec, nat = lam[order], vec[:, order], nat[order]
    vel_rows = np.array([lin.kept.index(n + j) for j in range(n)])
    pos_rows = [lin.kept.index(j) if j in lin.kept else -1 for j in range(n)]
    v_hat = vec[vel_rows, :]
    x_pos = jnp.stack([vec[i] if i >= 0 else jnp.zeros_like(vec[0]) for i in pos_rows])
    nonzero = nat > 1e-9 * jnp.maximum(jnp.max(nat), 1.0)
    shapes = jnp.where(nonzero, v_hat / jnp.where(nonzero, lam, 1.0), x_pos)
    big = jnp.argmax(jnp.abs(shapes), axis=0)
    pivot = jnp.take_along_axis(shapes, big[None, :], axis=0)
    shapes = shapes / jnp.where(jnp.abs(pivot) > 0, pivot, 1.0)
    kinetic = jnp.diagonal(lin.mass)[:, None] * jnp.abs(jnp.where(nonzero, v_hat, x_pos)) ** 2
    shares = kinetic / jnp.maximum(jnp.sum(kinetic, axis=0, keepdims=True), 1e-300)
    zeta = jnp.where(nat > 0, -lam.real / jnp.where(nat > 0, nat, 1.0), 0.0)
    return Modes(eigenvalues=lam, natural_frequency=nat / (2 * jnp.pi),
                 damped_frequency=jnp.abs(lam.imag) / (2 * jnp.pi), damping_ratio=zeta,
                 shapes=shapes, shares=shares)


def family_abscissa(modes: Modes, coordinates: tuple[int, ...], threshold: float = 0.5):
    """Largest real part among the modes whose kinetic energy lies mostly (share >
    `threshold`) in `coordinates` (e.g. the steering angles): the growth rate of that family.
    The selection is held fixed under differentiation, so the gradient is that of the selected
    eigenvalue. Works under ``vmap``; ``-inf`` if no mode qualifies."""
    share = jnp.sum(modes.shares[..., jnp.asarray(coordinates), :], axis=-2)
    member = jax.lax.stop_gradient(share) > threshold
    return jnp.max(jnp.where(member, modes.eigenvalues.real, -jnp.inf), axis=-1)


def _describe(shape, share, names, labels, top_share=0.8):
    order = np.argsort(share)[::-1]
    first = order[0]
    name = labels.get(names[first], names[first])
    if share[first] >= top_share or len(order) < 2:
        return name
    second = order[1]
    phase = np.angle(shape[second] / shape[first]) if abs(shape[first]) > 0 else 0.0
    rel = "in phase" if abs(phase) < np.pi / 4 else (
        "in anti-phase" if abs(phase) > 3 * np.pi / 4 else f"{np.degrees(phase):+.0f}°")
    return f"{name} + {labels.get(names[second], names[second])} ({rel})"


def mode_table(modes: Modes, names: tuple[str, ...],
               labels: Mapping[str, str] | None = None, *,
               pairs_once: bool = True) -> list[dict]:
    """Rows of a modal table (concrete :class:`Modes`, one linearisation).

    **Arguments:**

    - `modes`: from :func:`modal_analysis`.
    - `names`: coordinate names (``system.names``).
    - `labels`: optional readable name per coordinate (e.g. ``{"z_b": "body bounce"}``).
    - `pairs_once`: list a complex pair once (the member with ``Im λ > 0``).

    **Returns:**

    One dict per mode: ``mode`` (description from the kinetic-energy shares and the relative
    phase of the two largest), ``dominant`` (coordinate name), ``share`` (its energy share),
    ``eigenvalue_real``, ``eigenvalue_imag`` [1/s], ``natural_frequency_hz`` (``None`` for a
    real or zero eigenvalue: such a mode does not oscillate, and ``|λ|/2π`` of a decay rate is
    no frequency), ``damped_frequency_hz``, ``damping_ratio``, ``kind``
    (``oscillatory``/``real``/``zero``).
    """
    labels = dict(labels or {})
    lam = np.asarray(modes.eigenvalues)
    shapes, shares = np.asarray(modes.shapes), np.asarray(modes.shares)
    natural, damped = np.asarray(modes.natural_frequency), np.asarray(modes.damped_frequency)
    damping = np.asarray(modes.damping_ratio)
    rows = []
    for k, value in enumerate(lam):
        if pairs_once and value.imag < 0:
            continue
        kind = ("zero" if abs(value) < 1e-9 else
                "oscillatory" if abs(value.imag) > 1e-9 * abs(value) else "real")
        dom = int(np.argmax(shares[:, k]))
        mode = _describe(shapes[:, k], shares[:, k], names, labels)
        if kind != "oscillatory":
            # a real eigenvalue is a decay (or drift) rate, not a frequency: for the shimmy
            # model the tire-slip relaxation v/σ and the node time constant c4/B
            mode = f"{mode} ({'non-oscillatory' if kind == 'real' else 'neutral'})"
        rows.append(dict(
            mode=mode, dominant=names[dom],
            share=float(shares[dom, k]), eigenvalue_real=float(value.real),
            eigenvalue_imag=float(value.imag),
            natural_frequency_hz=float(natural[k]) if kind == "oscillatory" else None,
            damped_frequency_hz=float(damped[k]), damping_ratio=float(damping[k]),
            kind=kind))
    return rows


_COLUMNS = ("mode", "natural_frequency_hz", "damping_ratio", "eigenvalue_real",
            "eigenvalue_imag", "share", "kind")
#: The note under a Markdown modal table with non-oscillatory modes.
NO_FREQUENCY_NOTE = ("—: a real (or zero) eigenvalue is a decay (or drift) rate, not an "
                     "oscillation, so the mode has no natural frequency; its rate is "
                     "eigenvalue_real [1/s].")


def _cell(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def table_markdown(rows: list[dict], extra: tuple[str, ...] = ()) -> str:
    """A Markdown table of :func:`mode_table` rows (plus any `extra` columns first). A mode
    without a natural frequency (a real eigenvalue) shows "—" there, explained by
    :data:`NO_FREQUENCY_NOTE` under the table."""
    cols = tuple(extra) + _COLUMNS
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    text = head + "".join("| " + " | ".join(_cell(r[c]) for c in cols) + " |\n" for r in rows)
    if any(r["natural_frequency_hz"] is None for r in rows):
        text += "\n" + NO_FREQUENCY_NOTE + "\n"
    return text


def table_csv(rows: list[dict]) -> str:
    """The rows as CSV text (all fields; an empty cell where a value is ``None``, e.g. the
    natural frequency of a real mode)."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return buf.getvalue()
