"""The house's layering (docs/DESIGN.md): ``sim`` and ``usd_export`` never import the
application, no import circle between modules, and no module imports another module's private
names."""

from __future__ import annotations

import ast
import collections
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("warpgarment", "sim", "usd_export")


def _modules() -> dict:
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _imports(name: str, path: Path, modules: dict):
    """(imported module, imported names) of every import in a module, at any depth."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                yield (sub, ()) if sub in modules else (target, (alias.name,))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()


def test_the_leaf_packages_never_import_the_application():
    modules = _modules()
    for name, path in modules.items():
        if name.split(".")[0] in ("sim", "usd_export"):
            bad = [t for t, _ in _imports(name, path, modules) if t.split(".")[0] == "warpgarment"]
            assert not bad, f"{name} imports {bad}"


def test_no_import_circle_and_no_private_name_imported_across_modules():
    modules = _modules()
    graph = collections.defaultdict(set)
    for name, path in modules.items():
        for target, names in _imports(name, path, modules):
            if target in modules and target != name:
                graph[name].add(target)
                private = [n for n in names  # a dunder (__version__) is public
                           if n.startswith("_") and not (n.startswith("__") and n.endswith("__"))]
                assert not private, f"{name} imports {private} from {target}"

    state: dict = {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            assert state.get(nxt) != "open", "import circle: " + " -> ".join(
                path[path.index(nxt):] + [nxt])
            if nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for name in sorted(modules):
        if name not in state:
            visit(name, [name])


KERNEL_FACTORIES = {"hinge_kernels", "collision_kernels", "triangle_kernels", "vbd_kernels"}
"""Functions that build a module of Warp kernels (their kernels are nested definitions)."""


def test_no_file_over_600_lines_and_no_function_over_100():
    files = [p for d in (*PACKAGES, "tests", "bench", "docs") for p in (ROOT / d).rglob("*.py")]
    assert len(files) > 50
    long_files, long_functions = [], []
    for path in files:
        text = path.read_text()
        if text.count("\n") > 600:
            long_files.append(f"{path.relative_to(ROOT)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                    and node.name not in KERNEL_FACTORIES:
                lines = node.end_lineno - node.lineno + 1
                if lines > 100:
                    long_functions.append(f"{path.relative_to(ROOT)}:{node.name}: {lines} lines")
    assert not long_files and not long_functions, long_files + long_functions
