"""The experiments package's own import rules: its package ``__init__`` files import nothing of
the package, and it exports what it always did (import cycles, for every package, are the
business of tests/test_architecture.py)."""

from __future__ import annotations

import ast
from pathlib import Path

import experiments

ROOT = Path(experiments.__file__).resolve().parent
PACKAGE = "experiments"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _with_parents(name: str, known) -> set[str]:
    """``name`` and the packages above it (importing a.b.c runs a/__init__ and a/b/__init__)."""
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)} & set(known)


def import_graph() -> dict[str, set[str]]:
    """module -> the experiments modules it imports (anywhere in its body)."""
    mods = _modules()
    graph = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative import
                    pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    pkg = pkg[: len(pkg) - node.level + 1]
                    base = ".".join(pkg + ([base] if base else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                if t.split(".")[0] == PACKAGE:
                    graph[mod] |= _with_parents(t, mods)
        graph[mod] -= _with_parents(mod, mods)  # a module's own packages run before it
    return graph


def test_package_inits_import_nothing_of_the_package():
    """A package __init__ that imported its modules would close a cycle with each of them."""
    graph = import_graph()
    for mod, path in _modules().items():
        if path.name == "__init__.py":
            assert graph[mod] == set(), (mod, graph[mod])


def test_top_level_exports():
    names = ["Scene", "load_scene", "SCHEMA", "Field", "Sweep", "load_sweep", "RunResult",
             "run_scene", "execute_run", "run_sweep", "summary_table", "collect_metadata",
             "ResultStore", "field_errors", "curve_l2_error", "stiffness_ratio",
             "nonlinearity_index", "check_golden", "update_golden", "write_report", "reproduce"]
    for name in names:
        assert callable(getattr(experiments, name)) or isinstance(getattr(experiments, name),
                                                                  dict), name
        assert name in experiments.__all__
