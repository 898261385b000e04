"""Import rules of the layout (CONTRIBUTING.md), read from the source with ``ast``.

- ``geom/_kernels/`` imports nothing from ``geom`` outside ``geom/_kernels/`` and
  ``geom/_jit.py``: kernels are plain numba functions and know no result type.
- ``sim`` uses ``geom``'s public names only: ``geom`` itself, the names in
  ``geom.__all__`` and its public submodules.
- ``import geom`` loads neither ``sim`` nor the optional or test-only modules.

The first two read the files without importing them, so a rule is checked even where the
import would fail or be slow.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
KERNELS = ROOT / "geom" / "_kernels"
SIM = ROOT / "sim"


def _module_name(path):
    """Dotted module name of a file under the repository root (``geom/_kernels/mesh.py``
    -> ``geom._kernels.mesh``; a package's ``__init__.py`` is the package)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path):
    """Every import in ``path`` (nested ones included) as ``(line, module, names)``.

    ``module`` is absolute (relative imports resolved against the file's package);
    ``names`` are the imported names of a ``from`` import, ``()`` for ``import x``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name, ()) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            found.append((node.lineno, module, tuple(alias.name for alias in node.names)))
    return found


def _geom_public():
    """``(names, submodules)``: ``geom.__all__`` and the public submodules, read from
    ``geom/__init__.py`` without importing it."""
    tree = ast.parse((ROOT / "geom" / "__init__.py").read_text(encoding="utf-8"))
    values = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            values[node.targets[0].id] = node.value
    names = {"__version__"}
    for element in values["__all__"].elts:
        if isinstance(element, ast.Starred):  # *_NAMES: the keys of the lazy table
            names.update(key.value for key in values[element.value.id].keys)
        else:
            names.add(element.value)
    submodules = {element.value for element in values["_SUBMODULES"].elts}
    return names, submodules


def _violations_of_kernels(path):
    bad = []
    for line, module, names in _imports(path):
        targets = [module] if not names else [f"{module}.{n}" for n in names]
        for target in targets:
            if target.split(".")[0] != "geom":
                continue
            allowed = target in ("geom._kernels", "geom._jit") or target.startswith(
                ("geom._kernels.", "geom._jit."))
            if not allowed:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {target}")
    return bad


def _violations_of_sim(path, public_names, public_submodules):
    bad = []
    for line, module, names in _imports(path):
        if module.split(".")[0] != "geom":
            continue
        where = f"{path.relative_to(ROOT)}:{line}"
        if module == "geom":
            bad.extend(f"{where} imports geom.{n} (not public)"
                       for n in names if n not in public_names and n not in public_submodules)
        elif module.split(".")[1] not in public_submodules or any(
                part.startswith("_") for part in module.split(".")):
            bad.append(f"{where} imports {module} (not a public module of geom)")
        else:
            bad.extend(f"{where} imports {module}.{n} (private)" for n in names
                       if n.startswith("_"))
    return bad


@pytest.mark.parametrize("path", sorted(KERNELS.glob("*.py")), ids=lambda p: p.name)
def test_kernels_import_only_kernels_and_jit(path):
    assert _violations_of_kernels(path) == []


@pytest.mark.parametrize("path", sorted(SIM.glob("*.py")), ids=lambda p: p.name)
def test_sim_imports_only_public_geom_names(path):
    names, submodules = _geom_public()
    assert _violations_of_sim(path, names, submodules) == []


def test_the_checks_catch_violations(tmp_path, monkeypatch):
    # The rules above must be able to fail: a kernel importing a result type and a sim
    # module reaching into geom's private or non-public modules are reported.
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    kernels = tmp_path / "geom" / "_kernels"
    kernels.mkdir(parents=True)
    (kernels / "bad.py").write_text(
        "from ..results import SegmentHits\nfrom .. import _jit\nfrom .slab import x\n"
        "def f():\n    import geom.shape\n")
    assert [v.split(" imports ")[1] for v in _violations_of_kernels(kernels / "bad.py")] == [
        "geom.results.SegmentHits", "geom.shape"]
    sim = tmp_path / "sim"
    sim.mkdir()
    (sim / "bad.py").write_text(
        "from geom._array import as_array\nfrom geom.shape import Shape\n"
        "from geom import Shape, _jit, KDTree\nfrom geom.validation import _private, as_array\n"
        "import geom\n")
    names, submodules = {"Shape", "KDTree"}, {"validation"}
    found = _violations_of_sim(sim / "bad.py", names, submodules)
    assert len(found) == 4, found
    assert all(word in " ".join(found) for word in ("geom._array", "geom.shape", "geom._jit",
                                                     "_private"))


def test_geom_public_table_is_read():
    names, submodules = _geom_public()
    assert {"Shape", "TriangleMesh", "KDTree", "union"} <= names
    assert {"predicates", "triangle", "dask"} <= submodules


def test_import_geom_loads_no_sim_dask_hypothesis_or_references():
    code = (
        "import sys, geom\n"
        "loaded = [m for m in ('sim', 'dask', 'hypothesis', 'geom._reference', 'geom.dask')"
        " if m in sys.modules]\n"
        "print(loaded)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
