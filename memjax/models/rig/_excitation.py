"""Excitations of the test rig: a sum of sines, with its time integral (the integrated
Lagrangian takes the absement of a prescribed displacement, as the road enters eq 64)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ...engine.internal import as_float_array, check_finite, check_positive, is_concrete


class MultiSine(eqx.Module):
    """s(t) = s_0 + Σ_j a_j sin(2π f_j t + φ_j), of a displacement [m] or a force [N].

    A force with an offset s_0 holds the device at a mean stroke s_0 / k, so that a record can
    explore a law on both sides of x = 0 although the device's response is asymmetric.

    **Arguments:**

    - `amplitudes`: (J,) a_j, finite.
    - `frequencies`: (J,) f_j [Hz], finite and > 0.
    - `phases`: (J,) φ_j [rad] or one value for all, finite. Default 0.
    - `offset`: s_0, finite. Default 0.
    """

    amplitudes: Float[Array, " J"] = eqx.field(converter=as_float_array)
    frequencies: Float[Array, " J"] = eqx.field(converter=as_float_array)
    phases: Float[Array, " J"] = eqx.field(converter=as_float_array, default=0.0)
    offset: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.0)

    def __check_init__(self):
        check_finite("MultiSine", "amplitudes", self.amplitudes)
        check_positive("MultiSine", "frequencies", self.frequencies)
        check_finite("MultiSine", "phases", self.phases)
        check_finite("MultiSine", "offset", self.offset)
        if is_concrete(self.amplitudes, self.frequencies, self.phases):
            shapes = {np.shape(self.amplitudes), np.shape(self.frequencies)}
            if np.ndim(self.phases) != 0:
                shapes.add(np.shape(self.phases))
            if len(shapes) != 1 or np.ndim(self.amplitudes) != 1:
                raise ValueError("MultiSine: amplitudes, frequencies and phases must be 1-D "
                                 f"arrays of one length (got shapes {sorted(shapes)})")

    def value(self, t) -> Float[Array, ""]:
        """s(t)."""
        w = 2 * jnp.pi * self.frequencies
        return self.offset + jnp.sum(self.amplitudes * jnp.sin(w * t + self.phases))

    def integral(self, t) -> Float[Array, ""]:
        """∫_0^t s = s_0 t + Σ_j a_j (cos φ_j − cos(2π f_j t + φ_j)) / (2π f_j)."""
        w = 2 * jnp.pi * self.frequencies
        swing = jnp.cos(self.phases) - jnp.cos(w * t + self.phases)
        return self.offset * t + jnp.sum(self.amplitudes * swing / w)
