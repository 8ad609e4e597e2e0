"""Synthetic measurements: the rig's histories with seeded Gaussian noise."""

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float


def measure(signals: Float[Array, "*S T"], noise, key) -> Float[Array, "*S T"]:
    """`signals` plus independent Gaussian noise whose standard deviation on each signal
    (row) is `noise` times that signal's RMS: a relative noise level, as a sensor's accuracy
    class is stated.

    **Arguments:**

    - `signals`: (..., T) clean histories (e.g. ``RigHistory.signals()``, or a programme's
      (records, 2, T)).
    - `noise`: relative noise level, >= 0 (0.01 is 1 % of each signal's RMS).
    - `key`: a ``jax.random`` key (the realisation).

    **Returns:**

    Measured histories, shaped like `signals`.
    """
    if not isinstance(noise, jax.core.Tracer) and not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be finite and >= 0 (got {noise!r})")
    signals = jnp.asarray(signals, float)
    if signals.ndim < 1 or signals.shape[-1] < 2:
        raise ValueError(f"signals must be an array (..., samples) with samples >= 2 (got "
                         f"shape {signals.shape})")
    rms = jnp.sqrt(jnp.mean(signals**2, axis=-1, keepdims=True))
    return signals + noise * rms * jax.random.normal(key, signals.shape, signals.dtype)
