"""The code's structure: the layer order of docs/architecture.md, and dvc.yaml dependencies that
follow the imports.

Both read the imports statically (``ast``; every ``import``/``from … import`` of ``gompst``
anywhere in a file, including inside functions and ``TYPE_CHECKING`` blocks), so a lazy import
counts like a top-level one.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import yaml

from gompst.config import REPO_ROOT

SRC = REPO_ROOT / "src"
PACKAGE = SRC / "gompst"


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def module_file(name: str) -> Path | None:
    """The file of module ``name`` (``gompst.x.y``), or None if it is not a module."""
    base = SRC.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


class _Imports(ast.NodeVisitor):
    """``import``/``from … import`` of ``gompst`` anywhere in a module, except inside
    ``if TYPE_CHECKING:`` (annotations only, never run)."""

    def __init__(self) -> None:
        self.found: set[str] = set()

    def visit_If(self, node: ast.If) -> None:
        test = node.test
        name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
        if name == "TYPE_CHECKING":
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        self.found.update(a.name for a in node.names if a.name.split(".")[0] == "gompst")

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if not node.module or node.level or node.module.split(".")[0] != "gompst":
            return
        self.found.add(node.module)
        exports = lazy_exports(node.module)
        for alias in node.names:
            if module_file(f"{node.module}.{alias.name}") is not None:
                self.found.add(f"{node.module}.{alias.name}")
            elif alias.name in exports:
                self.found.add(exports[alias.name])


@cache
def lazy_exports(package: str) -> dict[str, str]:
    """A package's ``_EXPORTS = {name: module}`` (names its ``__getattr__`` loads on first use);
    empty when it has none."""
    path = module_file(package)
    if path is None or path.name != "__init__.py":
        return {}
    for node in ast.parse(path.read_text()).body:
        target = node.targets[0] if isinstance(node, ast.Assign) else getattr(node, "target", None)
        if getattr(target, "id", None) == "_EXPORTS" and node.value is not None:
            return ast.literal_eval(node.value)
    return {}


@cache
def direct_imports(path: Path) -> frozenset[str]:
    """The ``gompst`` modules ``path`` imports (``from gompst.x import y`` counts ``gompst.x``
    and, when it is a module or a lazy export of ``gompst.x``, the module of ``y``)."""
    visitor = _Imports()
    visitor.visit(ast.parse(path.read_text(), str(path)))
    return frozenset(m for m in visitor.found if module_file(m) is not None)


def has_code(path: Path) -> bool:
    """Whether a module holds more than a docstring and constant assignments (an
    ``__init__.py`` that only names the package need not be a stage dependency)."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            continue
        if isinstance(node, ast.ImportFrom) and node.module == "__future__":
            continue
        return True
    return False


def with_parents(name: str) -> set[str]:
    """``gompst.a.b`` → {gompst, gompst.a, gompst.a.b}: importing a module runs its packages'
    ``__init__`` too."""
    parts = name.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts) + 1)}


def transitive_imports(path: Path) -> set[str]:
    seen: set[str] = set()
    todo = [m for name in direct_imports(path) for m in with_parents(name)]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(m for dep in direct_imports(module_file(name)) for m in with_parents(dep))
    return seen


# ---------------------------------------------------------------------------------- layers
def layers() -> list[tuple[str, ...]]:
    """The numbered list under ``## Layers`` of docs/architecture.md: the module prefixes of
    each layer, lowest first."""
    text = (REPO_ROOT / "docs" / "architecture.md").read_text()
    section = text.split("\n## Layers", 1)[1].split("\n## ", 1)[0]
    out = []
    for line in section.splitlines():
        if re.match(r"^\d+\. ", line):
            out.append(tuple(re.findall(r"`(gompst[\w.]*)`", line)))
    return out


def layer_of(module: str, order: list[tuple[str, ...]]) -> int:
    """Index of the layer whose longest prefix matches ``module``."""
    best, best_len = None, -1
    for index, prefixes in enumerate(order):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_len:
                best, best_len = index, len(prefix)
    assert best is not None, f"module {module} is in no layer of docs/architecture.md"
    return best


def test_architecture_lists_the_layers():
    order = layers()
    assert len(order) >= 5
    assert all(order), "every layer names at least one module"


def test_no_module_imports_from_a_layer_above_it():
    order = layers()
    wrong = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        if name == "gompst":
            continue
        mine = layer_of(name, order)
        for dep in direct_imports(path):
            if dep != "gompst" and layer_of(dep, order) > mine:
                wrong.append(
                    f"{name} (layer {mine + 1}) imports {dep} ({layer_of(dep, order) + 1})"
                )
    assert not wrong, "imports against docs/architecture.md's layer order:\n" + "\n".join(wrong)


def test_no_import_cycles_between_packages():
    """Sub-packages (robot, data, cell, …) import each other one way only."""
    edges = set()
    for path in PACKAGE.rglob("*.py"):
        src = module_name(path).split(".")[:2]
        for dep in direct_imports(path):
            dst = dep.split(".")[:2]
            if len(src) == 2 and len(dst) == 2 and src != dst:
                edges.add((src[1], dst[1]))
    both = sorted(f"{a} <-> {b}" for a, b in edges if (b, a) in edges and a < b)
    assert not both, f"packages importing each other: {both}"


# ---------------------------------------------------------------------------------- dvc.yaml
def _stage_scripts() -> dict[str, tuple[Path, list[str]]]:
    """Stage name → (its script under stages/, its deps) for every ``python stages/…`` stage
    (a matrix or foreach stage once, by its name)."""
    stages = yaml.safe_load((REPO_ROOT / "dvc.yaml").read_text())["stages"]
    out = {}
    for name, stage in stages.items():
        body = stage.get("do", stage)
        match = re.search(r"python (stages/\S+\.py)", body["cmd"])
        if match:
            out[name] = (REPO_ROOT / match.group(1), [str(d) for d in body.get("deps", [])])
    return out


def _covered(path: str, deps: list[str]) -> bool:
    return any(path == d or path.startswith(d.rstrip("/") + "/") for d in deps)


def test_dvc_stages_depend_on_every_module_they_import():
    """A library module a stage imports (directly or through other modules) but does not list
    would let ``dvc repro`` call stale results up to date after an edit there. Modules without
    code (a package's docstring and version) are not required."""
    scripts = _stage_scripts()
    assert scripts, "no python stages found in dvc.yaml"
    missing = []
    for stage, (script, deps) in sorted(scripts.items()):
        assert _covered(str(script.relative_to(REPO_ROOT)), deps), f"{stage}: lists no script"
        for name in sorted(transitive_imports(script)):
            path = module_file(name)
            if not has_code(path):
                continue
            rel = str(path.relative_to(REPO_ROOT))
            if not _covered(rel, deps):
                missing.append(f"{stage}: {rel}")
    assert not missing, "dvc.yaml deps miss imported modules:\n" + "\n".join(missing)
