"""What already held before issue 15 and must keep holding ("Held"): no input is evaluated as
code or handed to a shell, and no stored file is unpickled.

The other held cases have their tests elsewhere: a SIGKILL at any moment then a resume
(test_fault_tolerance.py::test_sweep_killed_at_random_moments_completes_on_rerun), 1 worker,
2 workers and Dask (test_fault_tolerance.py::test_real_runs_are_bit_identical_...), SIGINT
(test_lost_results.py::test_signal_on_a_pool_sweep_..., SIGINT parametrisation), schema
errors (test_bad_input.py::test_bad_scene_file_exits_two_with_one_line_and_writes_nothing).

The source scan reads every product module with :mod:`ast` (nothing imported) and fails,
naming the file and line, on a call of ``eval``, ``exec``, ``compile``, ``__import__``,
``os.system``, ``os.popen``, ``os.exec*``/``os.spawn*``, any call with ``shell=True``, a
subprocess call whose command is not a list literal, ``pickle.load``/``loads`` outside the
one place that unpickles its own child's answer (experiments/run/runner.py: the task and the
result of a run in a fresh process, through a pipe, never a file), and ``np.load`` without
``allow_pickle=False``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("heatsim", "reference_fem", "experiments", "paper_figures")
#: the modules allowed to call pickle.loads, and why (see the module docstring)
PICKLE_OK = {"experiments/run/runner.py"}
SUBPROCESS_CALLS = {"run", "Popen", "call", "check_call", "check_output"}


def _name(func) -> str:
    """``a.b.c`` of a call's function (attributes joined), '' when not a plain name."""
    parts = []
    while isinstance(func, ast.Attribute):
        parts.append(func.attr)
        func = func.value
    if isinstance(func, ast.Name):
        parts.append(func.id)
        return ".".join(reversed(parts))
    return ""


def offences(path: Path, rel: str) -> list[str]:
    """Every forbidden call of one source file, as ``file:line: what``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=rel)):
        if not isinstance(node, ast.Call):
            continue
        name = _name(node.func)
        where = f"{rel}:{node.lineno}"
        kw = {k.arg: k.value for k in node.keywords if k.arg}
        if name in ("eval", "exec", "compile", "__import__", "builtins.eval", "builtins.exec"):
            found.append(f"{where}: {name}()")
        if name in ("os.system", "os.popen") or name.startswith(("os.exec", "os.spawn")):
            found.append(f"{where}: {name}()")
        shell = kw.get("shell")
        if shell is not None and not (isinstance(shell, ast.Constant) and shell.value is False):
            found.append(f"{where}: shell=...")
        if name.startswith("subprocess.") and name.split(".")[-1] in SUBPROCESS_CALLS:
            if not node.args or not isinstance(node.args[0], ast.List):
                found.append(f"{where}: {name} with a command that is not a list")
        if name in ("pickle.load", "pickle.loads") and rel not in PICKLE_OK:
            found.append(f"{where}: {name}()")
        if name in ("np.load", "numpy.load"):
            ap = kw.get("allow_pickle")
            if not (isinstance(ap, ast.Constant) and ap.value is False):
                found.append(f"{where}: np.load without allow_pickle=False")
    return found


def test_no_input_is_evaluated_handed_to_a_shell_or_unpickled():
    files = [p for pkg in PACKAGES for p in sorted((REPO / pkg).rglob("*.py"))]
    assert len(files) > 50  # the scan sees the product
    bad = [o for p in files for o in offences(p, p.relative_to(REPO).as_posix())]
    assert not bad, "\n".join(bad)


def test_the_scan_catches_each_forbidden_call(tmp_path):
    """The scan itself can fail: one file with each forbidden form is reported line by line."""
    src = tmp_path / "bad.py"
    src.write_text("import os, pickle, subprocess\nimport numpy as np\n"
                   "eval('1')\nexec('x = 1')\nos.system('ls')\n"
                   "subprocess.run('ls', shell=True)\nsubprocess.run(cmd)\n"
                   "pickle.loads(b'')\nnp.load('f.npy')\nnp.load('f.npy', allow_pickle=True)\n"
                   "np.load('f.npz', allow_pickle=False)\nsubprocess.run(['ls'])\n")
    lines = sorted({int(o.split(":")[1]) for o in offences(src, "bad.py")})
    assert lines == [3, 4, 5, 6, 7, 8, 9, 10]


def test_a_fields_file_holding_a_pickled_object_is_refused_not_unpickled(tmp_path):
    """A fields npz with an object array (which np.load would unpickle with
    allow_pickle=True) is reported as unreadable by the figures' reader and as corrupt by the
    store, never loaded."""
    from experiments.sweep.store import ResultStore
    from paper_figures.resultset import ResultSet, UnreadableResult

    (tmp_path / "fields").mkdir()
    path = tmp_path / "fields" / "0123456789abcdef.npz"
    np.savez(path, points=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(UnreadableResult, match="pickle"):
        ResultSet(tmp_path).fields("0123456789abcdef")
    with pytest.raises(ValueError, match="pickle"):
        ResultStore(tmp_path).load_fields("0123456789abcdef")
