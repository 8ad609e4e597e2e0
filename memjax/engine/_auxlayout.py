"""Named blocks of a system's auxiliary states.

A system has one flat vector of auxiliary first-order states (``State.aux``, ``n_aux`` of
:class:`~memjax.engine.IntegratedLagrangian`): the tire slip angles of eq 78, the kernel states
of fractional elements, any state a model adds. When several parts of a model own states, each
needs its own slice of that vector, and the offsets must agree in the rates, the forces and the
initial state. An :class:`AuxLayout` holds those offsets once, by name.
"""

import math
from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float


def _block_shape(name, shape) -> tuple[int, ...]:
    shape = (shape,) if not isinstance(shape, (tuple, list)) else tuple(shape)
    if not shape or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                            for n in shape):
        raise ValueError(f"AuxLayout: block {name!r} must have a size that is a positive integer "
                         f"or a tuple of them (got {shape!r})")
    return shape


class AuxLayout(eqx.Module):
    """Named blocks of the auxiliary state vector, in the order given.

    Each block has a shape: an integer (a vector of that many states) or a tuple (for example
    ``(2, damper.n_states)`` for the kernel states of two identical fractional dampers). The
    blocks are laid out one after the other; :attr:`size` is the ``n_aux`` of the system.

    ```python
    layout = memjax.AuxLayout(slip=2, c4=(2, damper.n_states))
    system = memjax.IntegratedLagrangian(..., aux_rate=rates, n_aux=layout.size)

    def rates(t, state, args):
        aux = layout.split(state.aux)          # {"slip": (2,), "c4": (2, m)}
        return layout.join(slip=slip_rates(aux["slip"]),
                           c4=damper.state_rates(aux["c4"], deflections))
    ```

    **Arguments:**

    - `**blocks`: name = shape of each block, in layout order.
    """

    blocks: tuple[tuple[str, tuple[int, ...]], ...] = eqx.field(static=True)

    def __init__(self, **blocks: int | tuple[int, ...]):
        if not blocks:
            raise ValueError("AuxLayout: give at least one block, as name=size")
        self.blocks = tuple((name, _block_shape(name, shape)) for name, shape in blocks.items())

    @property
    def names(self) -> tuple[str, ...]:
        """The block names, in layout order."""
        return tuple(name for name, _ in self.blocks)

    @property
    def size(self) -> int:
        """Total number of auxiliary states (the system's ``n_aux``)."""
        return sum(math.prod(shape) for _, shape in self.blocks)

    def slices(self) -> dict[str, slice]:
        """Each block's slice of the flat vector."""
        out, start = {}, 0
        for name, shape in self.blocks:
            out[name] = slice(start, start + math.prod(shape))
            start = out[name].stop
        return out

    def split(self, aux: Float[ArrayLike, "*batch n_aux"]) -> dict[str, Float[Array, "..."]]:
        """The blocks of `aux`, by name, each reshaped to ``batch + shape``.

        **Arguments:**

        - `aux`: auxiliary states, shape ``(*batch, size)``.

        **Returns:**

        A dict ``name -> array`` in layout order.
        """
        aux = jnp.asarray(aux)
        if aux.ndim == 0 or aux.shape[-1] != self.size:
            raise ValueError(f"AuxLayout.split: aux must have a last axis of length {self.size} "
                             f"(the layout's size; got shape {aux.shape})")
        batch = aux.shape[:-1]
        shapes = dict(self.blocks)
        return {name: aux[..., s].reshape(batch + shapes[name])
                for name, s in self.slices().items()}

    def join(self, parts: Mapping[str, ArrayLike] | None = None,
             **named: ArrayLike) -> Float[Array, "*batch n_aux"]:
        """The flat vector from one array per block, the inverse of :meth:`split`.

        **Arguments:**

        - `parts` or `**named`: every block, by name, each of shape ``batch + shape`` with the
          same ``batch``.

        **Returns:**

        An array of shape ``(*batch, size)``.
        """
        parts = {**(parts or {}), **named}
        missing = [n for n in self.names if n not in parts]
        unknown = [n for n in parts if n not in self.names]
        if missing or unknown:
            raise ValueError(f"AuxLayout.join: give exactly the blocks {list(self.names)} "
                             f"(missing {missing}, unknown {unknown})")
        flat, batch = [], None
        for name, shape in self.blocks:
            part = jnp.asarray(parts[name])
            n = len(shape)
            if part.ndim < n or part.shape[part.ndim - n:] != shape:
                raise ValueError(f"AuxLayout.join: block {name!r} must end in shape {shape} "
                                 f"(got {part.shape})")
            here = part.shape[:part.ndim - n]
            if batch is None:
                batch = here
            elif here != batch:
                raise ValueError(f"AuxLayout.join: block {name!r} has leading shape {here}, "
                                 f"the others {batch}")
            flat.append(part.reshape(here + (-1,)))
        return jnp.concatenate(flat, axis=-1)

    def zeros(self, batch: tuple[int, ...] = (), dtype=float) -> Float[Array, "*batch n_aux"]:
        """Zero auxiliary states, shape ``(*batch, size)``."""
        return jnp.zeros(tuple(batch) + (self.size,), dtype)
