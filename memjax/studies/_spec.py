"""What a sweep runs over: a cartesian :class:`Grid` or a list of :class:`Cases`."""

from __future__ import annotations

import abc
import hashlib
import json
from collections.abc import Mapping, Sequence

import numpy as np


def _as_values(owner: str, name: str, values) -> np.ndarray:
    array = np.asarray(values)
    if array.ndim == 0:
        array = array[None]
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{owner}: {name} must be a non-empty 1-D sequence of numbers "
                         f"(got shape {array.shape})")
    if not (np.issubdtype(array.dtype, np.number) or array.dtype == np.bool_):
        raise ValueError(f"{owner}: {name} must be numeric (got dtype {array.dtype})")
    return array


class AbstractSpec(abc.ABC):
    """The members of a sweep and the labelled dimensions that their results come back on."""

    @property
    @abc.abstractmethod
    def dims(self) -> tuple[str, ...]:
        """Names of the result dimensions."""

    @property
    @abc.abstractmethod
    def shape(self) -> tuple[int, ...]:
        """Sizes of the result dimensions."""

    @abc.abstractmethod
    def members(self) -> dict[str, np.ndarray]:
        """Every member's parameters: ``{name: (size,) array}``, in row-major order of `dims`."""

    @abc.abstractmethod
    def coords(self) -> dict:
        """Coordinates of the result Dataset (in the form ``xarray.Dataset(coords=...)`` takes)."""

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names (the keys of each member)."""
        return tuple(self.members())

    @property
    def size(self) -> int:
        """Number of members."""
        return int(np.prod(self.shape))

    def fingerprint(self) -> str:
        """SHA-256 of the kind of spec, its dimensions and every member's parameter values (names,
        dtypes, bytes): two specs with the same fingerprint run the same members."""
        digest = hashlib.sha256()
        digest.update(json.dumps({"kind": type(self).__name__, "dims": self.dims,
                                  "shape": self.shape}).encode())
        for name, values in self.members().items():
            digest.update(name.encode() + b"\0" + str(values.dtype).encode() + b"\0")
            digest.update(np.ascontiguousarray(values).tobytes())
        return digest.hexdigest()


class Grid(AbstractSpec):
    """The cartesian product of parameter values: ``Grid(D=[0.04, 0.05], v0=[0.1, 0.2, 0.3])``
    has 6 members and results on dimensions ``("D", "v0")`` with those values as coordinates.

    **Arguments:**

    - `**axes`: ``name=values``, each a non-empty 1-D sequence of numbers (a scalar counts as a
      length-1 axis). The dtype is kept (floats stay float64, integers stay integers), so that
      two grids with the same axis sizes and dtypes share one compiled program.
    """

    def __init__(self, **axes):
        if not axes:
            raise ValueError("Grid: give at least one axis, e.g. Grid(v0=[0.1, 0.2])")
        self.axes = {name: _as_values("Grid", name, values) for name, values in axes.items()}

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(v.size for v in self.axes.values())

    def members(self) -> dict[str, np.ndarray]:
        mesh = np.meshgrid(*self.axes.values(), indexing="ij")
        return {name: m.ravel() for name, m in zip(self.axes, mesh)}

    def coords(self) -> dict:
        return dict(self.axes)

    def __repr__(self) -> str:
        return f"Grid({', '.join(f'{n}: {v.size}' for n, v in self.axes.items())})"


class Cases(AbstractSpec):
    """An explicit list of members, each a ``{name: value}`` dict with the same names; results
    come back on one dimension ``case`` (``0 .. n−1``) with the parameters as coordinates
    along it.

    **Arguments:**

    - `cases`: a non-empty sequence of mappings from parameter name to a number.
    """

    def __init__(self, cases: Sequence[Mapping]):
        cases = list(cases)
        if not cases or not all(isinstance(c, Mapping) for c in cases):
            raise ValueError("Cases: give a non-empty list of {name: value} dicts")
        names = tuple(cases[0])
        for i, case in enumerate(cases):
            if set(case) != set(names):
                raise ValueError(f"Cases: case {i} has parameters {sorted(case)}, case 0 has "
                                 f"{sorted(names)}; every case must name the same parameters")
        if "case" in names:
            raise ValueError("Cases: 'case' is the name of the result dimension; rename that "
                             "parameter")
        self._values = {name: _as_values("Cases", name, [c[name] for c in cases])
                        for name in names}
        self._n = len(cases)

    @property
    def dims(self) -> tuple[str, ...]:
        return ("case",)

    @property
    def shape(self) -> tuple[int, ...]:
        return (self._n,)

    def members(self) -> dict[str, np.ndarray]:
        return dict(self._values)

    def coords(self) -> dict:
        coords = {"case": np.arange(self._n)}
        coords.update({name: ("case", values) for name, values in self._values.items()})
        return coords

    def __repr__(self) -> str:
        return f"Cases({self._n} cases of {', '.join(self._values)})"


def as_spec(grid_or_list) -> AbstractSpec:
    """A :class:`Grid` or :class:`Cases` as is; a list of dicts as :class:`Cases`."""
    if isinstance(grid_or_list, AbstractSpec):
        return grid_or_list
    if isinstance(grid_or_list, Mapping):
        raise ValueError("a sweep over a dict is ambiguous: use Grid(**values) for the "
                         "cartesian product or Cases([...]) for a list of members")
    if isinstance(grid_or_list, Sequence) and not isinstance(grid_or_list, str | bytes):
        return Cases(grid_or_list)
    raise ValueError(f"expected a Grid, Cases or a list of dicts (got "
                     f"{type(grid_or_list).__name__})")
