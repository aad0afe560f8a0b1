"""No import cycle among the experiments modules (imports inside functions count, and so does
the package ``__init__`` that importing a submodule runs); and the experiments package exports
what it always did."""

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


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_among_experiments_modules():
    graph = import_graph()
    assert "experiments.run.runner" in graph
    assert "experiments.studies.kinds" in graph["experiments.run.runner"]  # a function import
    assert cycles(graph) == []


def test_the_cycle_check_finds_a_cycle():
    graph = import_graph()
    graph["experiments.atomic"] = graph["experiments.atomic"] | {"experiments.sweep.store"}
    found = cycles(graph)
    assert any({"experiments.atomic", "experiments.sweep.store"} <= set(c) for c in found)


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
