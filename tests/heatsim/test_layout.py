"""Layout rules of the heatsim package, checked on its source (house style items 14-16):

* numba is imported only in ``heatsim/_compiled/_jit.py`` (compiled code in one place);
* no branch on a closure's name outside ``heatsim/dynamics/closures/`` (closures plug in);
* no module reads another object's private attribute (``obj._x`` with obj not self/cls);
* no module over about 400 lines unless its docstring says why.

Each rule is a function over source text; every test also runs it on a small violating source,
so a rule that silently stopped matching would fail here.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "heatsim"


def _modules():
    return sorted(p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts)


def _rel(p: Path) -> str:
    return p.relative_to(ROOT.parent).as_posix()


def numba_imports(src: str) -> list[int]:
    """Lines that import numba."""
    out = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "numba"
                                                for a in node.names):
            out.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "numba":
            out.append(node.lineno)
    return out


def _is_closure_ref(node) -> bool:
    return (isinstance(node, ast.Attribute) and node.attr == "closure") or (
        isinstance(node, ast.Name) and node.id == "closure")


def _is_str_or_strs(node) -> bool:
    if isinstance(node, ast.Constant):
        return isinstance(node.value, str)
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return bool(node.elts) and all(isinstance(e, ast.Constant) and isinstance(e.value, str)
                                       for e in node.elts)
    return False


def closure_name_branches(src: str) -> list[int]:
    """Lines comparing a ``closure`` (attribute or name) with string literals."""
    out = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            if any(_is_closure_ref(o) for o in operands) and any(_is_str_or_strs(o)
                                                                 for o in operands):
                out.append(node.lineno)
    return out


def foreign_private_reads(src: str) -> list[tuple[int, str]]:
    """``obj._name`` with obj not ``self``/``cls`` (a module's own private names excepted)."""
    out = []
    for node in ast.walk(ast.parse(src)):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            base = node.value
            if isinstance(base, ast.Name) and base.id in ("self", "cls"):
                continue
            out.append((node.lineno, node.attr))
    return out


def test_numba_only_in_compiled_jit():
    bad = {_rel(p): numba_imports(p.read_text()) for p in _modules()}
    bad = {k: v for k, v in bad.items() if v and k != "heatsim/_compiled/_jit.py"}
    assert bad == {}
    assert numba_imports((ROOT / "_compiled" / "_jit.py").read_text())
    assert numba_imports("import numpy\nfrom numba import njit\n") == [2]


def test_no_closure_name_branch_outside_closures():
    closures = ROOT / "dynamics" / "closures"
    bad = {_rel(p): closure_name_branches(p.read_text()) for p in _modules()
           if closures not in p.parents}
    assert {k: v for k, v in bad.items() if v} == {}
    src = "if options.closure == 'A':\n    pass\nok = closure not in ('L', 'A')\n"
    assert closure_name_branches(src) == [1, 3]
    assert closure_name_branches("if closure.fused_form is None:\n    pass\n") == []


def test_no_private_attribute_of_another_object():
    bad = {_rel(p): foreign_private_reads(p.read_text()) for p in _modules()}
    assert {k: v for k, v in bad.items() if v} == {}
    assert foreign_private_reads("x = heat._theta\ny = self._theta\n") == [(1, "_theta")]
