"""One run: the fail-safe worker wrapper, and the run function chosen by the scene.

:func:`run_scene` is the default run function: it runs the study the scene names with
``study.kind`` (experiments.studies.kinds: the surface model and its FEM references, a
configuration of the speed-against-error study, a calibration). :func:`execute_run` is what
executors call in a worker: it rebuilds the Scene, makes the task's run context current
(experiments.run.context), calls a run function, adds the scene parameters and the run id to
the row, and turns any exception into a ``failed`` row, so a sweep goes on when one run fails.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import threading
import time
import traceback

from experiments.run.context import active
from experiments.run.result import CURVE_COLUMNS, CURVE_MODELS, RunResult, empty_curves
from experiments.scene.scene import Scene

__all__ = ["RunResult", "run_scene", "execute_run", "scene_columns", "CURVE_MODELS",
           "MAX_TIME_LIMIT", "check_time_limit"]

#: the longest per-run time limit (s): 30 days; SIGALRM's timer cannot take much more
MAX_TIME_LIMIT = 30 * 86400.0

#: one run at a time per process: simulate_scene captures warnings with the process-global
#: warnings.catch_warnings, so concurrent runs in threads (a Dask worker) would mix messages
_RUN_LOCK = threading.Lock()


class RunTimeout(BaseException):
    """Raised in a run that exceeds its time limit (BaseException: run code cannot swallow it)."""


def _on_alarm(signum, frame):
    raise RunTimeout


def check_time_limit(value, what: str = "--time-limit") -> float | None:
    """A per-run time limit in seconds: None, or a finite number in (0, MAX_TIME_LIMIT];
    otherwise a ParameterError naming ``what``, the range and the value."""
    from heatsim.errors import ParameterError

    if value is None:
        return None
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not 0.0 < float(value) <= MAX_TIME_LIMIT:
        raise ParameterError(f"{what} must be a number of seconds in (0, {MAX_TIME_LIMIT:g}] "
                             f"(30 days), got {value!r}")
    return float(value)


def scene_columns(scene: Scene) -> dict:
    """The scene's parameters as dotted columns (SI), plus run_id and name (the study.* keys
    only for a study's runs), and the size of the scene's own units in SI
    (``units.length_in_m``, ``units.force_in_N``), so that a reader of runs.csv converts a
    value back to the scene's units without a unit table of its own."""
    from experiments.scene.units import FORCE_UNITS, LENGTH_UNITS

    cols = {"run_id": scene.run_id, "name": scene.name}
    study = scene["study.kind"] != "scene"
    for k, v in scene.values.items():
        if k != "name" and (study or not k.startswith("study.")):
            cols[k] = v
    cols["units.length_in_m"] = LENGTH_UNITS[scene["units.length"]]
    cols["units.force_in_N"] = FORCE_UNITS[scene["units.force"]]
    return cols


def run_scene(scene: Scene) -> RunResult:
    """Run what ``scene`` asks for: the run function of its ``study.kind``
    (``"scene"``: the heat-analogy model and the FEM references it asks for)."""
    from experiments.studies.kinds import study_kind

    return study_kind(scene["study.kind"]).run(scene)


def execute_run(task) -> dict:
    """Worker entry point: ``task = (run_fn, scene_dict[, time_limit[, context]])`` ->
    plain-data result; never raises. ``context`` (a RunContext) is current during the run.
    ``time_limit`` (s): a run still going after it is recorded as failed (SIGALRM
    in a process's main thread: serial and pool; elsewhere, e.g. in a Dask worker thread, the
    run goes to a child Python process that is killed at the limit, see `_execute_in_child`).

    The returned dict has ``row`` (scene columns + status, message, metrics, timings),
    ``curves`` (dict of lists, with run_id) and ``fields`` (dict of arrays).
    """
    run_fn, scene_dict, *rest = task
    time_limit = rest[0] if rest else None
    context = rest[1] if len(rest) > 1 else None
    scene = Scene.from_dict(scene_dict)
    row = scene_columns(scene)
    alarm = (time_limit is not None and hasattr(signal, "setitimer")
             and threading.current_thread() is threading.main_thread())
    if time_limit is not None and not alarm:  # e.g. a Dask worker thread
        return _execute_in_child(task, scene, row)
    t0 = time.perf_counter()
    try:
        with _RUN_LOCK, active(context):
            if alarm:
                old = signal.signal(signal.SIGALRM, _on_alarm)
                signal.setitimer(signal.ITIMER_REAL, float(time_limit))
            try:
                res = run_fn(scene)
            finally:
                if alarm:
                    signal.setitimer(signal.ITIMER_REAL, 0.0)
                    signal.signal(signal.SIGALRM, old)
        out_row = dict(res.row)
        out_row.setdefault("status", "ok")
        out_row.setdefault("message", "")
        curves = res.curves
        fields = dict(res.fields or {})
    except RunTimeout:
        out_row = {"status": "failed",
                   "message": f"RunTimeout: exceeded the per-run time limit of {time_limit:g} s"}
        curves = empty_curves()
        fields = {}
    except Exception as exc:  # a failed run is data, not a crash of the sweep
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" [{tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}]" if tb else ""
        out_row = {"status": "failed", "message": f"{type(exc).__name__}: {exc}{where}"}
        curves = empty_curves()
        fields = {}
    out_row["time.total"] = time.perf_counter() - t0
    row.update(out_row)
    if curves is None:
        curves = empty_curves()
    bad = set(curves["model"]) - set(CURVE_MODELS) if len(curves) else set()
    if bad:
        row["status"], row["message"] = "failed", f"unknown curve model(s) {sorted(bad)}"
    cdict = {c: curves[c].tolist() for c in CURVE_COLUMNS[1:]} if len(curves) else {
        c: [] for c in CURVE_COLUMNS[1:]}
    return {"run_id": scene.run_id, "row": row, "curves": cdict, "fields": fields}


#: seconds a child run process may take beyond the run's time limit (interpreter start, imports)
CHILD_STARTUP = 60.0

_CHILD = ("import pickle, sys; from experiments.run.runner import execute_run; "
          "sys.stdout.buffer.write(pickle.dumps(execute_run(pickle.loads(sys.stdin.buffer.read()))))")


def _execute_in_child(task, scene: Scene, row: dict) -> dict:
    """Run ``task`` in a child Python process, where SIGALRM enforces its time limit.

    For threads that cannot take a signal (Dask workers). The child inherits this process's
    ``sys.path`` so that ``run_fn`` unpickles; it is killed outright past the limit plus
    ``CHILD_STARTUP``; a child that dies is a failed row naming its exit status.
    """
    time_limit = float(task[2])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    t0 = time.perf_counter()
    try:
        out = subprocess.run([sys.executable, "-c", _CHILD], input=pickle.dumps(task),
                             capture_output=True, timeout=time_limit + CHILD_STARTUP,
                             check=True, env=env)
        return pickle.loads(out.stdout)
    except subprocess.TimeoutExpired:
        msg = f"RunTimeout: exceeded the per-run time limit of {time_limit:g} s (child killed)"
    except subprocess.CalledProcessError as exc:
        tail = exc.stderr.decode(errors="replace").strip().splitlines()[-1:] or [""]
        msg = f"WorkerLost: run process exited with status {exc.returncode}: {tail[0]}"
    row = dict(row, status="failed", message=msg)
    row["time.total"] = time.perf_counter() - t0
    return {"run_id": scene.run_id, "row": row, "fields": {},
            "curves": {c: [] for c in CURVE_COLUMNS[1:]}}
