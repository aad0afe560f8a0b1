"""Architecture rules of the repository, checked on the import graph of the product modules.

The product modules are every ``*.py`` file of the packages ``heatsim``, ``reference_fem``,
``experiments`` and ``paper_figures``. Their imports are read with :mod:`ast` (nothing is
imported), and the tests fail, naming the modules and the import lines, on:

(a) an import cycle between modules. Each strongly connected component of the module graph
    with more than one module is reported with one concrete cycle path and every import line
    inside the component;
(b) ``heatsim`` importing ``experiments``, ``reference_fem`` or ``paper_figures``. The one
    exception, allowed by name: ``heatsim/__init__.py``'s ``_MOVED`` table resolves the
    deprecated names ``SceneError`` and ``PointLoadWarning`` lazily by
    ``importlib.import_module``; the table may shrink, never grow;
(c) ``reference_fem`` importing anything of ``heatsim`` beyond ``heatsim.geometry`` (and its
    submodules) and ``heatsim.errors``;
(d) ``paper_figures`` importing a solver: anything of ``heatsim``, ``reference_fem`` or
    ``experiments`` (figures read result files only);
(e) a product file over :data:`MAX_LINES` lines whose module docstring does not state why.
    The convention: a line of the module docstring that starts with ``Length:`` followed by
    the reason, e.g. ``Length: one Newton solver with its line search; splitting it would
    split the algorithm.``

What counts as an import, and what it depends on:

- every ``import`` / ``from ... import`` statement, wherever it is (module level, inside
  functions, under ``if``/``try``); relative forms are resolved against the file's package;
- ``importlib.import_module(...)`` (and ``__import__``) with a literal string, with a
  subscript of a module-level dict literal of strings (each value counts: the lazy-export
  tables of ``heatsim/__init__.py``), or with an f-string of a literal package prefix
  (``f"paper_figures.{name}"`` counts as every module under ``paper_figures``); any other
  dynamic import is reported as one the checker cannot follow;
- ``import a.b.c`` and ``from a.b.c import x`` depend on the module ``a.b.c`` (its
  ``__init__`` when it is a package); ``from a.b import c`` depends on ``a.b.c`` when that is
  a module, else on ``a.b``'s ``__init__`` (the name is read from the package namespace).
  Parent packages that Python initialises on the way are not counted: a package's
  ``__init__`` re-exporting its submodules (STYLE.md 2) is not a cycle, while a submodule
  reading a name from its own package's ``__init__`` is;
- imports under ``if __name__ == "__main__":`` belong to the script, which runs as
  ``__main__``, not as the module: they are left out of the cycle graph but still count for
  rules (b)-(d); a module importing itself is not a cycle.

The checker's functions take the root directory and the package names, so
:func:`test_checker_reports_a_deliberate_cycle` and its neighbours point them at small fake
trees built in ``tmp_path``.
"""

from __future__ import annotations

import ast
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("heatsim", "reference_fem", "experiments", "paper_figures")
#: product files longer than this must give a reason in their module docstring (rule e)
MAX_LINES = 400
#: the docstring line that gives it
LENGTH_TAG = "Length:"
#: the one import of another package that heatsim may make (rule b): table, name -> module
MOVED_TABLE = "_MOVED"
ALLOWED_MOVED = {"SceneError": "experiments.errors", "PointLoadWarning": "reference_fem.errors"}
#: the packages paper_figures must not import (rule d)
SOLVERS = ("heatsim", "reference_fem", "experiments")


@dataclass(frozen=True)
class Import:
    """One dependency of a module on another, with the line that makes it."""

    importer: str  # dotted module name of the importing file ("pkg" for pkg/__init__.py)
    target: str  # dotted module name it depends on
    path: str  # the importing file, relative to the root
    line: int
    code: str  # the source line, stripped
    how: str = ""  # "" for a statement; else e.g. "importlib.import_module via _MOVED['X']"
    table: str | None = None  # the module-level dict a lazy import reads, and its key
    key: str | None = None
    main_only: bool = False  # under `if __name__ == "__main__":`

    @property
    def top(self) -> str:
        return self.target.split(".")[0]

    def where(self) -> str:
        return (f"{self.path}:{self.line}: {self.code}" + (f"  [{self.how}]" if self.how else "")
                + ("  [under __main__]" if self.main_only else ""))


@dataclass(frozen=True)
class Unresolved:
    """A dynamic import whose target the checker cannot read from the source."""

    path: str
    line: int
    code: str

    def where(self) -> str:
        return f"{self.path}:{self.line}: {self.code}"


# -- reading the tree -----------------------------------------------------------------------
def product_modules(root: Path, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """``{dotted module name: file}`` of every ``*.py`` file of ``packages`` under ``root``."""
    root = Path(root)
    mods: dict[str, Path] = {}
    for pkg in packages:
        if not (root / pkg / "__init__.py").is_file():
            raise FileNotFoundError(f"{root / pkg / '__init__.py'}: package {pkg} not found")
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path
    return mods


def _is_main_guard(node: ast.AST) -> bool:
    t = node.test if isinstance(node, ast.If) else None
    return (isinstance(t, ast.Compare) and isinstance(t.left, ast.Name)
            and t.left.id == "__name__" and len(t.comparators) == 1
            and isinstance(t.comparators[0], ast.Constant)
            and t.comparators[0].value == "__main__")


def _string_tables(tree: ast.Module) -> dict[str, list[tuple[str, str, int]]]:
    """Module-level ``NAME = {"key": "value", ...}`` dicts of strings: name -> entries."""
    tables = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            target, value = node.target, node.value
        else:
            continue
        if not (isinstance(target, ast.Name) and isinstance(value, ast.Dict)):
            continue
        entries = [(k.value, v.value, v.lineno) for k, v in zip(value.keys, value.values,
                                                                  strict=True)
                   if isinstance(k, ast.Constant) and isinstance(v, ast.Constant)
                   and isinstance(k.value, str) and isinstance(v.value, str)]
        if entries and len(entries) == len(value.keys):
            tables[target.id] = entries
    return tables


def _is_import_call(node: ast.AST) -> bool:
    if not isinstance(node, ast.Call) or not node.args:
        return False
    f = node.func
    return ((isinstance(f, ast.Attribute) and f.attr == "import_module")
            or (isinstance(f, ast.Name) and f.id in ("import_module", "__import__")))


def _resolve_relative(name: str, level: int, package: str) -> str:
    parts = package.split(".")
    if level - 1 >= len(parts):
        raise ValueError(f"relative import beyond the top-level package {package!r}")
    base = parts[: len(parts) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def module_imports(root: Path, name: str, path: Path, modules: dict[str, Path]
                   ) -> tuple[list[Import], list[Unresolved]]:
    """The dependencies of module ``name`` (file ``path``) read from its source."""
    root = Path(root)
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    tree = ast.parse(text, filename=str(path))
    rel = path.relative_to(root).as_posix()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tables = _string_tables(tree)
    found: list[Import] = []
    unresolved: list[Unresolved] = []

    def code(node) -> str:
        return lines[node.lineno - 1].strip()

    def add(target, node, main_only, line=None, **kw):
        line = node.lineno if line is None else line
        found.append(Import(name, target, rel, line, lines[line - 1].strip(),
                            main_only=main_only, **kw))

    def visit(node, main_only):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node, main_only)
        elif isinstance(node, ast.ImportFrom):
            base = (_resolve_relative(node.module or "", node.level, package) if node.level
                    else node.module)
            from_package = False
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if alias.name != "*" and sub in modules:
                    add(sub, node, main_only)
                else:
                    from_package = True
            if from_package:
                add(base, node, main_only)
        elif _is_import_call(node):
            arg = node.args[0]
            how = "importlib.import_module" if not (isinstance(node.func, ast.Name)
                                                    and node.func.id == "__import__") else (
                "__import__")
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                target = arg.value
                if target.startswith("."):
                    pkg = next((k.value.value for k in node.keywords if k.arg == "package"
                                and isinstance(k.value, ast.Constant)), None)
                    if pkg is None and len(node.args) > 1 and isinstance(node.args[1],
                                                                        ast.Constant):
                        pkg = node.args[1].value
                    if pkg is None:
                        unresolved.append(Unresolved(rel, node.lineno, code(node)))
                        return
                    stripped = target.lstrip(".")
                    target = _resolve_relative(stripped, len(target) - len(stripped), pkg)
                add(target, node, main_only, how=how)
            elif (isinstance(arg, ast.Subscript) and isinstance(arg.value, ast.Name)
                  and arg.value.id in tables):
                for key, value, line in tables[arg.value.id]:
                    add(value, node, main_only, line=line, table=arg.value.id, key=key,
                        how=f"{how} via {arg.value.id}[{key!r}]")
            elif (isinstance(arg, ast.JoinedStr) and arg.values
                  and isinstance(arg.values[0], ast.Constant)
                  and str(arg.values[0].value).endswith(".")):
                prefix = str(arg.values[0].value)
                targets = sorted(m for m in modules if m.startswith(prefix))
                if not targets:
                    unresolved.append(Unresolved(rel, node.lineno, code(node)))
                for target in targets:
                    add(target, node, main_only, how=f"{how} of an f-string {prefix}*")
            else:
                unresolved.append(Unresolved(rel, node.lineno, code(node)))
        for child in ast.iter_child_nodes(node):
            visit(child, main_only or _is_main_guard(node))

    visit(tree, False)
    return found, unresolved


def read_imports(root: Path, packages: Iterable[str] = PACKAGES
                 ) -> tuple[dict[str, Path], list[Import], list[Unresolved]]:
    """(modules, every dependency, every unresolved dynamic import) of the product tree."""
    modules = product_modules(root, packages)
    imports: list[Import] = []
    unresolved: list[Unresolved] = []
    for name, path in modules.items():
        found, missed = module_imports(root, name, path, modules)
        imports += found
        unresolved += missed
    return modules, imports, unresolved


# -- rule (a): cycles ----------------------------------------------------------------------
def _node(target: str, modules) -> str | None:
    """The product module a target names (the longest existing prefix), or None."""
    parts = target.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in modules:
            return cand
    return None


def import_graph(modules, imports) -> dict[str, dict[str, list[Import]]]:
    """``{module: {module it depends on: [imports making the edge]}}`` (rule a's graph)."""
    graph: dict[str, dict[str, list[Import]]] = {m: {} for m in modules}
    for imp in imports:
        tgt = _node(imp.target, modules)
        if imp.main_only or tgt is None or tgt == imp.importer:
            continue
        graph[imp.importer].setdefault(tgt, []).append(imp)
    return graph


def strongly_connected(graph) -> list[list[str]]:
    """Tarjan's strongly connected components (iterative), each sorted, in sorted order."""
    index, low, on, stack, comps = {}, {}, set(), [], []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    comps.append(sorted(comp))
    return sorted(comps)


def cycle_path(graph, component: list[str]) -> list[str]:
    """A shortest cycle through the first module of ``component``: [m0, m1, ..., m0]."""
    inside = set(component)
    start = component[0]
    prev = {}
    queue = deque([start])
    while queue:
        v = queue.popleft()
        for w in sorted(graph[v]):
            if w not in inside:
                continue
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [*reversed(path), start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    raise AssertionError(f"no cycle through {start} in {component}")


def cycle_reports(modules, imports) -> list[str]:
    """One report per import cycle (strongly connected component of more than one module)."""
    graph = import_graph(modules, imports)
    out = []
    for comp in strongly_connected(graph):
        if len(comp) < 2:
            continue
        path = cycle_path(graph, comp)
        lines = [f"import cycle among {len(comp)} modules: {', '.join(comp)}",
                 "  one cycle: " + " -> ".join(path)]
        for a, b in zip(path, path[1:], strict=False):
            lines.append(f"    {a} -> {b}: {graph[a][b][0].where()}")
        lines.append("  every import inside the cycle:")
        for a in comp:
            for b in sorted(graph[a]):
                if b in comp:
                    lines += [f"    {a} -> {b}: {imp.where()}" for imp in graph[a][b]]
        out.append("\n".join(lines))
    return out


# -- rules (b)-(d): layering ------------------------------------------------------------------
def _is_allowed_moved(imp: Import) -> bool:
    return (imp.importer == "heatsim" and imp.table == MOVED_TABLE
            and ALLOWED_MOVED.get(imp.key) == imp.target)


def layering_violations(imports) -> dict[str, list[str]]:
    """``{rule: [one line per forbidden import]}`` for rules (b), (c), (d)."""
    out = {"b": [], "c": [], "d": []}
    for imp in imports:
        src, top, t = imp.importer.split(".")[0], imp.top, imp.target
        if (src == "heatsim" and top in ("experiments", "reference_fem", "paper_figures")
                and not _is_allowed_moved(imp)):
            out["b"].append(f"{imp.importer} imports {t}: {imp.where()}")
        if src == "reference_fem" and top == "heatsim" and not (
                t == "heatsim.errors" or t == "heatsim.geometry"
                or t.startswith("heatsim.geometry.")):
            out["c"].append(f"{imp.importer} imports {t} (only heatsim.geometry.* and "
                            f"heatsim.errors are allowed): {imp.where()}")
        if src == "paper_figures" and top in SOLVERS:
            out["d"].append(f"{imp.importer} imports the solver module {t}: {imp.where()}")
    return out


def moved_table_violations(root: Path) -> list[str]:
    """Entries of heatsim/__init__.py's ``_MOVED`` table beyond the documented exception."""
    path = Path(root) / "heatsim" / "__init__.py"
    tables = _string_tables(ast.parse(path.read_text(encoding="utf-8")))
    rel = path.relative_to(root).as_posix()
    out = []
    for key, value, line in tables.get(MOVED_TABLE, []):
        if ALLOWED_MOVED.get(key) != value:
            out.append(f"{rel}:{line}: {MOVED_TABLE}[{key!r}] = {value!r} is not one of the "
                       f"allowed deprecated names {ALLOWED_MOVED}")
    return out


# -- rule (e): long files ------------------------------------------------------------------
def length_reason(text: str) -> str | None:
    """The reason given by a ``Length:`` line of the module docstring, or None."""
    doc = ast.get_docstring(ast.parse(text)) or ""
    for line in doc.splitlines():
        line = line.strip()
        if line.startswith(LENGTH_TAG) and line[len(LENGTH_TAG):].strip():
            return line[len(LENGTH_TAG):].strip()
    return None


def long_file_violations(root: Path, packages: Iterable[str] = PACKAGES,
                         max_lines: int = MAX_LINES) -> list[str]:
    """Product files over ``max_lines`` lines without a ``Length:`` reason, one line each."""
    out = []
    for path in product_modules(root, packages).values():
        text = path.read_text(encoding="utf-8")
        n = len(text.splitlines())
        if n > max_lines and length_reason(text) is None:
            out.append(f"{path.relative_to(root).as_posix()}: {n} lines > {max_lines}, and its "
                       f"module docstring has no '{LENGTH_TAG} <reason>' line")
    return out


# -- the rules on this repository ------------------------------------------------------------
@pytest.fixture(scope="module")
def tree():
    return read_imports(REPO)


def _report(title: str, items: list[str]) -> str:
    return f"{title} ({len(items)}):\n" + "\n".join(items)


def test_a_no_import_cycle(tree):
    modules, imports, _ = tree
    found = cycle_reports(modules, imports)
    assert not found, _report("import cycles between product modules", found)


def test_b_heatsim_imports_no_other_package(tree):
    found = layering_violations(tree[1])["b"]
    assert not found, _report("heatsim imports experiments, reference_fem or paper_figures",
                              found)


def test_b_heatsim_moved_table_is_the_documented_exception(tree):
    _, imports, _ = tree
    found = moved_table_violations(REPO)
    assert not found, _report("heatsim's _MOVED table grew", found)
    moved = {(i.key, i.target) for i in imports if _is_allowed_moved(i)}
    assert moved <= set(ALLOWED_MOVED.items())


def test_c_reference_fem_uses_only_geometry_and_errors_of_heatsim(tree):
    found = layering_violations(tree[1])["c"]
    assert not found, _report("reference_fem imports heatsim beyond heatsim.geometry and "
                              "heatsim.errors", found)


def test_d_paper_figures_imports_no_solver(tree):
    found = layering_violations(tree[1])["d"]
    assert not found, _report("paper_figures imports a solver", found)


def test_e_long_product_files_state_why():
    found = long_file_violations(REPO)
    assert not found, _report(f"product files over {MAX_LINES} lines without a "
                              f"'{LENGTH_TAG}' reason in their module docstring", found)


def test_every_dynamic_import_can_be_followed(tree):
    found = [u.where() for u in tree[2]]
    assert not found, _report("dynamic imports the checker cannot follow (use a literal, a "
                              "module-level dict of literals, or an f-string with a literal "
                              "package prefix)", found)


def test_the_checker_sees_the_known_edges(tree):
    """The reader finds imports of every form this repository uses (a guard against a checker
    that passes because it reads nothing)."""
    modules, imports, _ = tree
    assert {"heatsim", "heatsim.errors", "reference_fem.errors", "paper_figures.fig5"} <= set(
        modules)
    edges = {(i.importer, i.target) for i in imports}
    assert ("reference_fem.errors", "heatsim.errors") in edges  # module level
    assert ("reference_fem.solid", "heatsim.geometry.mesh") in edges  # inside a function
    assert ("heatsim", "heatsim.model.model") in edges  # lazy export table
    assert ("heatsim", "experiments.errors") in edges  # the _MOVED exception, allowed
    assert not layering_violations([i for i in imports if _is_allowed_moved(i)])["b"]


# -- the checker on deliberately broken trees ------------------------------------------------
def _write_tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    return root


CLEAN = {
    "heatsim/__init__.py": '"""Lazy exports."""\nimport importlib\n'
                           '_EXPORTS = {"Mesh": "heatsim.geometry.mesh"}\n'
                           f'{MOVED_TABLE} = {{"SceneError": "experiments.errors"}}\n'
                           "def __getattr__(name):\n"
                           "    if name in _MOVED:\n"
                           "        return importlib.import_module(_MOVED[name])\n"
                           "    return importlib.import_module(_EXPORTS[name])\n",
    "heatsim/errors.py": '"""Base errors."""\n',
    "heatsim/geometry/__init__.py": "from heatsim.geometry.mesh import Mesh\n",
    "heatsim/geometry/mesh.py": "from heatsim.errors import X\nfrom . import shapes\n",
    "heatsim/geometry/shapes.py": "from .. import errors\n",
    "heatsim/model/__init__.py": "from heatsim.model.model import Model\n",
    "heatsim/model/model.py": "from heatsim.geometry import Mesh\n",
    "reference_fem/__init__.py": "from reference_fem.solid import Solid\n",
    "reference_fem/errors.py": "from heatsim.errors import X\n",
    "reference_fem/solid.py": "from reference_fem.errors import X\n"
                              "def f():\n    from heatsim.geometry.mesh import Mesh\n",
    "experiments/__init__.py": "",
    "experiments/errors.py": "from heatsim.errors import HeatsimError\n",
    "experiments/run.py": "import heatsim.model\nimport reference_fem\n",
    "paper_figures/__init__.py": "import importlib\n"
                                 "def _module(n):\n"
                                 '    return importlib.import_module(f"paper_figures.{n}")\n',
    "paper_figures/fig.py": "from paper_figures import style\n"
                            'if __name__ == "__main__":\n    from paper_figures import main\n',
    "paper_figures/style.py": '"""Style.\n\nLength: a long but single table.\n"""\n'
                              + "X = 1\n" * 30,
}


def test_checker_finds_nothing_in_a_clean_tree(tmp_path):
    """Re-exporting __init__s, function-level, relative and lazy imports, the allowed _MOVED
    entry, a __main__ import and a long file with a reason are all fine."""
    root = _write_tree(tmp_path, CLEAN)
    modules, imports, unresolved = read_imports(root)
    assert not unresolved
    assert not cycle_reports(modules, imports)
    assert layering_violations(imports) == {"b": [], "c": [], "d": []}
    assert not moved_table_violations(root)
    assert not long_file_violations(root, max_lines=20)
    edges = {(i.importer, i.target) for i in imports}
    assert ("heatsim.geometry.shapes", "heatsim.errors") in edges  # `from .. import errors`
    assert ("heatsim.geometry.mesh", "heatsim.geometry.shapes") in edges  # `from . import`
    assert ("heatsim.model.model", "heatsim.geometry") in edges  # a package's __init__
    assert ("paper_figures", "paper_figures.fig") in edges  # f-string prefix
    assert ("reference_fem.solid", "heatsim.geometry.mesh") in edges  # inside a function


def test_checker_reports_a_deliberate_cycle(tmp_path):
    """The issue's "check it once against a deliberately added cycle", kept as a test: a
    three-module cycle through a function-level import, a relative import and an
    import_module literal, and a two-module cycle through a package's __init__."""
    files = dict(CLEAN)
    files["experiments/a.py"] = "from experiments.b import run\n"
    files["experiments/b.py"] = "def run():\n    from . import c\n"
    files["experiments/c.py"] = ('import importlib\n'
                                 'A = importlib.import_module("experiments.a")\n')
    files["heatsim/model/__init__.py"] = "from heatsim.model.model import Model\nDEFAULT = 1\n"
    files["heatsim/model/model.py"] = "from heatsim.model import DEFAULT\n"
    root = _write_tree(tmp_path, files)
    modules, imports, _ = read_imports(root)
    reports = cycle_reports(modules, imports)
    assert len(reports) == 2, reports
    abc = next(r for r in reports if "experiments.a" in r)
    assert abc.startswith("import cycle among 3 modules: experiments.a, experiments.b, "
                          "experiments.c")
    assert "one cycle: experiments.a -> experiments.b -> experiments.c -> experiments.a" in abc
    assert "experiments/b.py:2: from . import c" in abc
    assert 'experiments/c.py:2: A = importlib.import_module("experiments.a")' in abc
    model = next(r for r in reports if "heatsim.model" in r)
    assert "one cycle: heatsim.model -> heatsim.model.model -> heatsim.model" in model
    assert "heatsim/model/model.py:1: from heatsim.model import DEFAULT" in model
    # the same cycle under a __main__ guard is the script's, not the module's
    files["experiments/c.py"] = ('if __name__ == "__main__":\n'
                                 '    from experiments.a import x\n')
    root = _write_tree(tmp_path, files)
    assert len(cycle_reports(*read_imports(root)[:2])) == 1


def test_checker_reports_each_forbidden_import(tmp_path):
    files = dict(CLEAN)
    files["heatsim/heat.py"] = "def f():\n    from experiments.run import go\n"
    files["heatsim/__init__.py"] = CLEAN["heatsim/__init__.py"].replace(
        '"experiments.errors"}', '"experiments.errors", "Scene": "experiments.scene"}')
    files["reference_fem/linear.py"] = ("from heatsim.model.model import Model\n"
                                        "import heatsim\n")
    files["paper_figures/fig.py"] = ('import importlib\n'
                                     'M = importlib.import_module("reference_fem.solid")\n'
                                     'if __name__ == "__main__":\n'
                                     '    from experiments import run\n')
    files["paper_figures/dyn.py"] = "import importlib\ndef f(n):\n    importlib.import_module(n)\n"
    files["experiments/long.py"] = '"""No reason given."""\n' + "X = 1\n" * 30
    root = _write_tree(tmp_path, files)
    modules, imports, unresolved = read_imports(root)
    bad = layering_violations(imports)
    assert bad["b"] == [
        "heatsim imports experiments.scene: heatsim/__init__.py:4: _MOVED = {\"SceneError\": "
        "\"experiments.errors\", \"Scene\": \"experiments.scene\"}  [importlib.import_module "
        "via _MOVED['Scene']]",
        "heatsim.heat imports experiments.run: heatsim/heat.py:2: from experiments.run import go",
    ]
    assert [b.split(" (")[0] for b in bad["c"]] == ["reference_fem.linear imports "
                                                     "heatsim.model.model",
                                                     "reference_fem.linear imports heatsim"]
    assert "reference_fem/linear.py:2: import heatsim" in bad["c"][1]
    assert len(bad["d"]) == 2
    assert "paper_figures.fig imports the solver module reference_fem.solid" in bad["d"][0]
    assert "[under __main__]" in bad["d"][1]
    assert moved_table_violations(root) == [
        "heatsim/__init__.py:4: _MOVED['Scene'] = 'experiments.scene' is not one of the "
        f"allowed deprecated names {ALLOWED_MOVED}"]
    assert [u.where() for u in unresolved] == [
        "paper_figures/dyn.py:3: importlib.import_module(n)"]
    assert long_file_violations(root, max_lines=20) == [
        "experiments/long.py: 31 lines > 20, and its module docstring has no 'Length: "
        "<reason>' line"]
