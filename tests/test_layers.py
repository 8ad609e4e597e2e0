"""The house: each layer uses the others' public API only, and the docs cite files that exist.

Walks the imports of every module of the package (parsed, not run), of the benchmarks and of the
notebooks. A module of one layer (engine, elements, models, studies, paper, cli) may import private
(underscore-prefixed) modules of its own layer only; the benchmarks and notebooks none.
"""

import ast
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "memjax"
LAYERS = ("engine", "elements", "models", "studies", "paper", "cli")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(source: str, module: str, is_package: bool):
    """Absolute names imported by `source` (module `module`), with the imported names."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            name = node.module or ""
            target = (f"{base}.{name}" if name else base) if node.level else name
            yield target, tuple(a.name for a in node.names)


def _layer(name: str):
    """The layer of a module name: ``memjax.<layer>....``; the package's face (``memjax``
    and its private top-level modules, such as ``memjax._devices``) counts as the engine."""
    parts = name.split(".")
    if parts[0] != "memjax":
        return None
    if len(parts) == 1 or (len(parts) == 2 and parts[1].startswith("_")):
        return "engine"
    return parts[1]


def _private_parts(name: str, names=()):
    parts = name.split(".")[1:] + [n for n in names if n != "*"]
    return [p for p in parts if p.startswith("_") and not p.startswith("__")]


def _violations_of(source, module, is_package, own_layer):
    bad = []
    for target, names in _imports(source, module, is_package):
        if not target.startswith("memjax"):
            continue
        if _layer(target) == own_layer and own_layer is not None:
            continue
        if _private_parts(target, names):
            bad.append(f"{module}: imports {target} {list(names) or ''}".rstrip())
    return bad


def test_layers_use_each_others_public_api_only():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module_name(path)
        own = _layer(module)
        bad += _violations_of(path.read_text(), module, path.name == "__init__.py", own)
    assert not bad, "\n".join(bad)


def _upward_imports_of(source, module, is_package):
    """Imports of a layer above the importer's own (``LAYERS`` is the order, bottom first)."""
    own = LAYERS.index(_layer(module))
    return [f"{module}: imports {target}"
            for target, _ in _imports(source, module, is_package)
            if target.startswith("memjax") and LAYERS.index(_layer(target)) > own]


def test_no_import_runs_up_the_layers():
    """The engine knows no element, the general studies know nothing of the paper's studies,
    and nothing below the command line imports it. The package's face (``memjax/__init__.py``,
    which re-exports the engine and the elements) is the one exception."""
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "__init__.py":
            continue
        bad += _upward_imports_of(path.read_text(), _module_name(path), path.name == "__init__.py")
    assert not bad, "\n".join(bad)


def test_the_layer_walk_catches_an_upward_import():
    assert _upward_imports_of("from memjax.paper.stability import NEUTRAL\n",
                              "memjax.studies.spectral._statespace", False)
    assert _upward_imports_of("from ..models import shimmy\n", "memjax.engine._system", False)
    assert not _upward_imports_of("from memjax.studies.stability import linearize\n",
                                  "memjax.paper.stability._shimmy", False)


def _user_violations_of(source, module):
    """What a user's code (a benchmark, a notebook) may not import: private modules or names,
    and the ``internal`` namespaces the layers share among themselves."""
    bad = _violations_of(source, module, False, None)
    bad += [f"{module}: imports {target} {list(names) or ''}".rstrip()
            for target, names in _imports(source, module, False)
            if target.startswith("memjax") and ("internal" in target.split(".")
                                                or "internal" in names)]
    return bad


def test_benchmarks_and_notebooks_use_public_api_only():
    bad = []
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        bad += _user_violations_of(path.read_text(), f"benchmarks.{path.stem}")
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        for cell in cells:
            if cell["cell_type"] == "code":
                source = "".join(cell["source"])
                source = "\n".join(line for line in source.splitlines()
                                   if not line.lstrip().startswith(("%", "!")))
                bad += _user_violations_of(source, f"notebooks.{path.stem}")
    assert not bad, "\n".join(bad)


def test_user_code_walk_catches_an_internal_import():
    assert _user_violations_of("from memjax.studies.internal import write_json\n", "benchmarks.x")
    assert _user_violations_of("from memjax.engine import internal\n", "benchmarks.x")
    assert not _user_violations_of("from memjax.studies import run_sweep\n", "benchmarks.x")


def test_the_shared_helpers_are_internal_not_public():
    """The validators, atomic writes and mode helpers that layers share are reached through the
    ``internal`` namespaces only; the public namespaces hold what a user calls."""
    import memjax
    import memjax.engine.internal
    import memjax.studies.internal

    helpers = {"engine": ["as_float_array", "as_float_arrays", "check_finite", "check_in_range",
                          "check_nonnegative", "check_positive", "is_concrete"],
               "studies": ["atomic_write", "write_json", "write_text", "resolve_mode",
                           "adjoint_for", "AUTO_FORWARD_MAX", "Phases"]}
    for layer, names in helpers.items():
        public = getattr(memjax, layer)
        internal = getattr(public, "internal")
        for name in names:
            assert hasattr(internal, name), (layer, name)
            assert not hasattr(public, name), (layer, name)
            assert not hasattr(memjax, name), name


def test_the_walk_catches_a_private_import():
    """The check itself can fail: a model importing an engine module by its private name."""
    source = "from ...engine._simulate import simulate\n"
    assert _violations_of(source, "memjax.models.shimmy._model", False, "models")
    assert not _violations_of("from ...engine import simulate\n",
                              "memjax.models.shimmy._model", False, "models")
    assert not _violations_of("from ._model import strokes\n",
                              "memjax.models.shimmy._indicators", False, "models")


def _owner_of_private(target: str, names=()):
    """The package whose private module or name `target` (with `names`) reaches, or None."""
    parts = target.split(".")
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            return ".".join(parts[:i])
    if any(n.startswith("_") and not n.startswith("__") for n in names if n != "*"):
        return target
    return None


def _crossings_of(source, module, is_package):
    """Private modules or names of another package than the importer's own."""
    package = module if is_package else module.rpartition(".")[0]
    return [f"{module}: imports {target} {list(names) or ''}".rstrip()
            for target, names in _imports(source, module, is_package)
            if target.startswith("memjax")
            and _owner_of_private(target, names) not in (None, package)]


def test_private_modules_are_used_by_their_own_package_only():
    """Within a layer too: a sub-package (``paper.stability``, ``models.shimmy``) reaches the
    helpers of its parent through their public or ``internal`` names, not their private
    modules (``studies._atomic``)."""
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        bad += _crossings_of(path.read_text(), _module_name(path), path.name == "__init__.py")
    assert not bad, "\n".join(bad)


def test_the_package_walk_catches_a_crossing():
    assert _crossings_of("from .._atomic import write_json\n",
                         "memjax.paper.stability._report", False)
    assert not _crossings_of("from ..internal import write_json\n",
                             "memjax.paper.stability._report", False)
    assert not _crossings_of("from ._atomic import write_json\n", "memjax.studies._store", False)


_CITED = re.compile(r"(?<![\w/.])((?:docs|tests|benchmarks|notebooks|memjax)/"
                    r"[\w./-]+\.(?:md|py|ipynb|json|toml|png))")


@pytest.mark.parametrize("folder", ["memjax", "docs", "README.md", "benchmarks", "notebooks"])
def test_cited_paths_exist(folder):
    """Every repository path cited in the code and the docs names a file that exists."""
    base = ROOT / folder
    files = [base] if base.is_file() else [p for p in base.rglob("*")
                                            if p.suffix in (".py", ".md", ".ipynb")]
    missing = []
    for path in files:
        text = path.read_text(encoding="utf-8")
        if re.search(r"\bNOTES\b", text):
            missing.append(f"{path.relative_to(ROOT)}: cites NOTES (the team's notes on the "
                           "paper, not in the repository)")
        for cited in _CITED.findall(text):
            cited = cited.rstrip(".")
            if not (ROOT / cited).exists():
                missing.append(f"{path.relative_to(ROOT)}: {cited}")
    assert not missing, "\n".join(missing)
