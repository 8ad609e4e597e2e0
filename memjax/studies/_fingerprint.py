"""What decides a sweep's results, as one canonical description and its hash: the identity of
a store (:class:`memjax.studies.ChunkStore`), so that a store answers only for the sweep that
filled it.

:func:`describe_callable` turns a member function into a JSON-serialisable description of
everything bound to it: its module and qualified name, a hash of its code (bytecode and
constants, so an edited function is another function), its default arguments, the values of
its closure cells, the code of the module-level functions it names, and, through
``functools.partial``, bound methods, ``equinox.Module`` fields and dataclass fields, the
same of every callable and value reachable from it (arrays by dtype, shape and a SHA-256 of
their bytes). Library callables (whose code comes with the installed package) are named, not
read: their code is pinned by the package versions that the store also records. A value
that has none of these forms (an open file, a generator, an object of an arbitrary class) is
not fingerprintable: :class:`Unfingerprintable` names where it was found.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import json
import math
import sys
import types
from pathlib import PurePath

import numpy as np

#: Packages whose callables are named only: their code is fixed by their installed version,
#: which a store records (:func:`versions`).
LIBRARIES = ("memjax", "jax", "jaxlib", "diffrax", "equinox", "numpy", "optax", "lineax",
             "optimistix", "builtins", "functools", "math", "operator")
_MAX_DEPTH = 40


class Unfingerprintable(ValueError):
    """A member function holds a value whose state cannot be described (see module docs)."""


def versions() -> dict[str, str]:
    """Versions of the packages whose code decides a result (memjax, jax, jaxlib, diffrax,
    equinox, numpy) and of Python."""
    import diffrax
    import equinox
    import jax
    import jaxlib

    from .. import __version__

    return {"memjax": __version__, "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "diffrax": diffrax.__version__, "equinox": equinox.__version__,
            "numpy": np.__version__, "python": sys.version.split()[0]}


def numerics() -> dict:
    """The numerical settings a result depends on: JAX's 64-bit mode and default backend."""
    import jax

    return {"x64": bool(jax.config.jax_enable_x64), "backend": jax.default_backend()}


def digest(description) -> str:
    """SHA-256 of a JSON-serialisable description, keys sorted."""
    text = json.dumps(description, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _library(obj) -> bool:
    module = getattr(obj, "__module__", None) or ""
    return module.split(".")[0] in LIBRARIES


def _name(obj) -> str:
    return f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', repr(obj))}"


def _const(const) -> str:
    if isinstance(const, types.CodeType):
        return _code(const)
    if isinstance(const, frozenset):  # its repr's order changes with the hash seed
        return "frozenset(" + ",".join(sorted(map(_const, const))) + ")"
    if isinstance(const, tuple):
        return "(" + ",".join(map(_const, const)) + ")"
    return repr(const)


def _code(code: types.CodeType) -> str:
    """SHA-256 of a code object's bytecode, constants and names (not its line numbers)."""
    h = hashlib.sha256(code.co_code)
    for const in code.co_consts:
        h.update(_const(const).encode() + b"\0")
    h.update(repr(code.co_names).encode())
    return h.hexdigest()


def _array(x) -> dict:
    array = np.ascontiguousarray(np.asarray(x))
    if array.dtype == object:
        raise Unfingerprintable("an object array")
    return {"array": str(array.dtype), "shape": list(array.shape),
            "sha256": hashlib.sha256(array.tobytes()).hexdigest()}


class _Describer:
    def __init__(self):
        self._active: set[int] = set()

    def __call__(self, obj, where: str, depth: int = 0):
        if depth > _MAX_DEPTH:
            raise Unfingerprintable(f"{where}: nested too deeply")
        if obj is None or isinstance(obj, bool | str):
            return obj
        if isinstance(obj, int):
            return {"int": str(obj)}
        if isinstance(obj, float):
            return {"float": obj.hex() if math.isfinite(obj) else repr(obj)}
        if isinstance(obj, complex):
            return {"complex": [obj.real.hex(), obj.imag.hex()]}
        if isinstance(obj, bytes):
            return {"bytes": hashlib.sha256(obj).hexdigest()}
        if isinstance(obj, enum.Enum):
            return {"enum": _name(type(obj)), "value": self(obj.value, where, depth + 1)}
        if isinstance(obj, PurePath):
            return {"path": str(obj)}
        if isinstance(obj, np.generic | np.ndarray) or _is_jax_array(obj):
            try:
                return _array(obj)
            except Unfingerprintable as exc:
                raise Unfingerprintable(f"{where}: {exc}") from None
        if isinstance(obj, np.dtype):
            return {"dtype": str(obj)}
        key = id(obj)
        if key in self._active:
            return {"cycle": _name(type(obj))}
        self._active.add(key)
        try:
            return self._compound(obj, where, depth + 1)
        finally:
            self._active.discard(key)

    def _compound(self, obj, where, depth):
        if isinstance(obj, list | tuple):
            return {type(obj).__name__: [self(v, f"{where}[{i}]", depth)
                                         for i, v in enumerate(obj)]}
        if isinstance(obj, dict):
            return {"dict": sorted([[self(k, where, depth),
                                     self(v, f"{where}[{k!r}]", depth)]
                                    for k, v in obj.items()], key=json.dumps)}
        if isinstance(obj, set | frozenset):
            return {"set": sorted((self(v, where, depth) for v in obj), key=json.dumps)}
        if isinstance(obj, functools.partial):
            return {"partial": self(obj.func, f"{where}.func", depth),
                    "args": self(obj.args, f"{where}.args", depth),
                    "keywords": self(obj.keywords, f"{where}.keywords", depth)}
        if isinstance(obj, types.MethodType):
            return {"method": self(obj.__func__, where, depth),
                    "self": self(obj.__self__, f"{where}.__self__", depth)}
        if isinstance(obj, types.ModuleType):
            return {"module": obj.__name__}
        if isinstance(obj, type):
            return {"type": _name(obj)}
        if isinstance(obj, types.FunctionType):
            return self._function(obj, where, depth)
        if isinstance(obj, types.BuiltinFunctionType | types.BuiltinMethodType):
            return {"builtin": _name(obj)}
        if dataclasses.is_dataclass(obj):  # equinox modules are dataclasses
            fields = {f.name: self(getattr(obj, f.name, None), f"{where}.{f.name}", depth)
                      for f in dataclasses.fields(obj)}
            return {"dataclass": _name(type(obj)), "fields": fields,
                    **self._own_code(type(obj), where, depth)}
        if _library(obj) and callable(obj):  # e.g. a jax.custom_jvp function, a PjitFunction
            return {"library": _name(obj)}
        raise Unfingerprintable(
            f"{where}: a {type(obj).__module__}.{type(obj).__qualname__} holds state that "
            "memjax cannot fingerprint")

    def _own_code(self, cls, where, depth) -> dict:
        """The code of a user class's ``__call__`` (a library class is pinned by its version)."""
        if _library(cls):
            return {}
        call = getattr(cls, "__call__", None)
        return ({"call": self(call, f"{where}.__call__", depth)}
                if isinstance(call, types.FunctionType) else {})

    def _function(self, fn: types.FunctionType, where, depth):
        out = {"function": _name(fn)}
        if _library(fn):
            return out
        out["code"] = _code(fn.__code__)
        out["defaults"] = self(fn.__defaults__, f"{where} (defaults)", depth)
        out["kwdefaults"] = self(fn.__kwdefaults__, f"{where} (defaults)", depth)
        names = fn.__code__.co_freevars
        cells = fn.__closure__ or ()
        closure = {}
        for name, cell in zip(names, cells):
            try:
                value = cell.cell_contents
            except ValueError:  # an empty cell: a name not bound yet
                value = None
            closure[name] = self(value, f"{_name(fn)} (closure value {name!r})", depth)
        out["closure"] = closure
        out["globals"] = self._globals(fn, depth)
        for attr in ("batched",):  # the batched form run_sweep takes instead of fn
            if hasattr(fn, attr):
                out[attr] = self(getattr(fn, attr), f"{_name(fn)}.{attr}", depth)
        return out

    def _globals(self, fn, depth) -> dict:
        """The functions among the module globals that the code names, by name and code.
        Global data is not read (a counter or a cache would make every call another sweep):
        pass a setting that decides the result as a partial argument or a closure value."""
        del depth
        out = {}
        names = set(fn.__code__.co_names)
        for const in fn.__code__.co_consts:  # names used by nested functions and lambdas
            if isinstance(const, types.CodeType):
                names.update(const.co_names)
        for name in sorted(names):
            value = fn.__globals__.get(name)
            if isinstance(value, types.FunctionType) and value is not fn:
                out[name] = {"function": _name(value),
                             **({} if _library(value) else {"code": _code(value.__code__)})}
        return out


def _is_jax_array(obj) -> bool:
    module = type(obj).__module__ or ""
    return module.startswith(("jax", "jaxlib")) and hasattr(obj, "dtype") and hasattr(
        obj, "shape") and not callable(obj)


def describe_callable(fn) -> dict:
    """A JSON-serialisable description of `fn` and everything bound to it (module docs);
    raises :class:`Unfingerprintable` naming the value that has none."""
    if not callable(fn):
        raise Unfingerprintable(f"fn must be callable (got {type(fn).__name__})")
    where = (_name(fn) if isinstance(fn, types.FunctionType | functools.partial)
             else f"fn (a {type(fn).__module__}.{type(fn).__qualname__})")
    return _Describer()(fn, where)


def _check_key(fn_key) -> str:
    if not (isinstance(fn_key, str) and fn_key.strip()):
        raise ValueError(f"fn_key must be a non-empty string that names fn and everything "
                         f"that decides its results (got {fn_key!r})")
    return fn_key


def _check_metadata(metadata) -> dict:
    from collections.abc import Mapping

    if not isinstance(metadata, Mapping) or not all(isinstance(k, str) for k in metadata):
        raise ValueError(f"metadata must be a dict with string keys (got "
                         f"{type(metadata).__name__})")
    try:
        return json.loads(json.dumps(dict(metadata), allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"metadata must be JSON-serialisable with finite numbers ({exc})") \
            from None


def sweep_identity(fn, spec_fingerprint: str, chunk_size: int, *, fn_key=None,
                   metadata=None) -> dict:
    """What decides the results of a stored sweep, part by part (the manifest's
    ``identity``): the member function (its name and the hash of :func:`describe_callable`,
    or the caller's `fn_key` in its place), the members' fingerprint, the chunk size, the
    caller's `metadata`, :func:`numerics` and :func:`versions`."""
    inner = fn
    while isinstance(inner, functools.partial):
        inner = inner.func
    name = _name(inner if isinstance(inner, types.FunctionType | types.MethodType | type)
                 else type(inner))
    if fn_key is not None:
        member = {"name": name, "key": _check_key(fn_key)}
    else:
        try:
            member = {"name": name, "sha256": digest(describe_callable(fn))}
        except Unfingerprintable as exc:
            raise ValueError(
                f"fn: {exc}, so a store cannot tell its results from another fn's: pass "
                "fn_key='...', a name of your own that changes whenever fn's results would, "
                "or a fn built from partial arguments, closures and equinox modules") from None
    return {"member": member, "members": spec_fingerprint, "chunk_size": int(chunk_size),
            "metadata": {} if metadata is None else _check_metadata(metadata),
            "numerics": numerics(), "versions": versions()}
