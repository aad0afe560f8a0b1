"""One run of the invalidation study: a model, in equilibrium on the validation case, meets a
change that invalidates what it precomputed (experiments.studies.pareto.changes), and the time
to its first accurate update after the change is measured (docs/SPEED_VS_ERROR.md).

Both states are measured against SVK P2 references (``study.reference.*``): the case before
the change (cached, shared with the speed-against-error study) and after it (the changed
material, contact, or the cut solid), at the surface-net nodes that both keep; errors are the
relative RMS field error over the reference contact displacement after the change (s).

After the change the model is brought up to date and updated until it settles:

- FEM models (``study.model`` fem_linear_prefactored, condensed_linear, fem_corotational)
  redo what the change invalidated, then one update, which is exact for them:
  stiffness / cut: assembly, factorisation (and the patch's compliance columns, or the
  element stiffnesses), the mesh surgery included for the cut; contact: the prefactored
  model only forms the new load (its factor holds, supports unchanged), the condensed model
  solves the new patch's compliance columns with its factor, the co-rotational model
  prepares the new contact loads; the co-rotational update starts from its current state;
- surface models are rebuilt (heat operators and factorisations, closure; for the stiffness
  and contact changes the steady heat solve is reused, its operator does not change) and
  stepped from the state they were in (positions, velocities, temperatures of the nodes
  kept) with ``model.step`` at the post-change load until the docs/MODEL.md §4 equilibrium
  (or ``study.max_steps``); a kinematic contact that moves is ramped in.

"Accurate" (``study.accurate_band`` = b, default 0.1): an update u_k is accurate when it and
every later one are within b e_inf of the model's own converged post-change answer u_inf,
|u_j - u_inf|_rms / s <= b e_inf for all j >= k, where e_inf is that answer's error against
the post-change reference; so e_j <= (1 + b) e_inf: within the model's converged error + 10 %.
``time_first_accurate`` is the wall time from the change to that update. The absolute
reading ``time_within`` is the time to the first update from which the error stays below
``study.accurate_error`` (default 5 %); NaN when the model never gets there.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from experiments.calibration.case_model import CaseModel
from experiments.calibration.staircase import Staircase, kinematic_ramp
from experiments.run.result import RunResult, empty_curves
from experiments.studies.pareto.changes import (
    cut_faces,
    cut_net,
    cut_problem,
    post_scene,
    rescaled_calibration,
)

__all__ = ["settle_index", "Setting", "adapt_surface", "adapt_fem", "run_invalidation"]


def settle_index(dist, tol: float) -> int:
    """The first index k with ``dist[j] <= tol`` for every j >= k (len(dist) if none)."""
    d = np.asarray(dist, float)
    bad = np.flatnonzero(~(d <= tol))
    return 0 if bad.size == 0 else int(bad[-1] + 1)


def _rms(U, V, s) -> float:
    return float(np.sqrt(np.mean(np.sum((np.asarray(U) - np.asarray(V)) ** 2, axis=1))) / s)


class Setting:
    """The two states of a run: problems, references, node maps (built once per run)."""

    def __init__(self, scene):
        from experiments.run.build import build_contact, build_mesh, build_supports
        from experiments.run.references import fem_problem, solve
        from experiments.studies.pareto.measure import reference_scene

        self.scene, self.kind = scene, scene["study.change"]
        self.mesh = build_mesh(scene)
        self.contact = build_contact(scene, self.mesh)
        self.supports = build_supports(scene, self.mesh)
        self.after = post_scene(scene)
        rsc0, rsc1 = reference_scene(scene), reference_scene(self.after)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            p0 = fem_problem(rsc0, self.mesh, self.contact)
            self.removed = None
            if self.kind == "cut":
                self.removed = cut_faces(scene, self.mesh,
                                         np.asarray(self.mesh.faces)[p0.patch.faces])
                p1, ids = cut_problem(p0, self.mesh, self.removed,
                                      scene["study.change_cut_layers"])
            else:
                mesh1 = build_mesh(rsc1)
                p1 = fem_problem(rsc1, mesh1, build_contact(rsc1, mesh1))
                ids = np.arange(self.mesh.n_nodes)
            r0, r1 = solve(p0, "svk"), solve(p1, "svk")
        if self.kind == "cut":
            _, _, _, kept = cut_net(self.mesh, self.supports, self.contact, self.removed)
            keep = np.zeros(self.mesh.n_nodes, dtype=bool)
            keep[kept] = True
            self.nodes = np.flatnonzero(keep & (ids >= 0))  # net nodes both keep
            self.net_index = np.cumsum(keep) - 1  # old net id -> id on the cut net
        else:
            self.nodes = np.arange(self.mesh.n_nodes)
            self.net_index = np.arange(self.mesh.n_nodes)
        self.fem_ids = ids  # old net id -> FEM surface id after the change
        self.ref0 = np.asarray(r0.surface_displacement[-1])[: self.mesh.n_nodes]
        self.ref1 = np.asarray(r1.surface_displacement[-1])[ids[self.nodes]]
        self.s = abs(float(r1.displacement[-1]))
        self.s0 = abs(float(r0.displacement[-1]))
        self.ref_wall = (float(r0.wall_time), float(r1.wall_time))

    def errors_before(self, U_net) -> float:
        """Error of a field on the net's nodes against the reference before the change."""
        return _rms(U_net, self.ref0, self.s0)

    def errors_after(self, U_nodes) -> float:
        """Error of a field on :attr:`nodes` against the reference after the change."""
        return _rms(U_nodes, self.ref1, self.s)


def adapt_surface(setting: Setting) -> dict:
    """A surface model: equilibrium before, rebuild, steps after. Returns the errors
    against the post-change reference per step (``errors``, from the carried state on), the
    distance to the last state (``dist``), the cumulative step wall times (``cum``), the
    rebuild time, the final field ``U_post`` at the evaluation nodes."""
    from heatsim.dynamics.integrate import equilibrium_reached

    scene, kind = setting.scene, setting.kind
    hold = scene["study.hold"]
    F = scene["load.peak"]
    cm0 = CaseModel(scene)
    d_hat = -np.asarray([0.0, 0.0, 1.0]) if scene["load.direction"] == "compressive" else \
        np.asarray([0.0, 0.0, 1.0])
    m0 = cm0.model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = m0.simulate(Staircase((F,), hold, d_hat, kinematic_ramp(m0, (F,))),
                         record_every=10 ** 9, on_instability="return")
    U_before = np.asarray(tr.final_positions) - m0.X
    e_pre = setting.errors_before(U_before)
    st0 = m0.state
    # -- the change ---------------------------------------------------------------------
    t0 = time.perf_counter()
    cm1 = CaseModel(setting.after) if kind != "cut" else CaseModel(scene)
    if kind == "cut":
        net, sup, c, kept = cut_net(cm0.mesh, cm0.supports, cm0.contact, setting.removed)
        cm1.mesh, cm1.supports, cm1.contact = net, sup, c
        from experiments.run.build import build_parameters

        cm1.params = build_parameters(scene, net)
    else:
        kept = np.arange(cm0.mesh.n_nodes)
        if kind == "stiffness" and scene["model.calibration"]:
            cm1.params = rescaled_calibration(cm1.params, scene, setting.after)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m1 = cm1.model() if kind == "cut" or m0.heat_kind != "steady" else \
            _with_heat(cm1, m0)
    m1.state.P[:] = st0.P[kept]
    m1.state.V[:] = st0.V[kept]
    m1.state.T[:] = st0.T[kept]
    t_rebuild = time.perf_counter() - t0
    # -- steps to the new equilibrium ---------------------------------------------------
    sel = setting.net_index[setting.nodes]  # the evaluation nodes on the new net
    n_max = scene["study.max_steps"]
    dt = m1.time_step_bound(1.25 * F, d_hat)[0]
    ramp = kinematic_ramp(m1, (F,)) if kind == "contact" else 0.0
    n_ramp = max(1, int(np.ceil(ramp / dt))) if ramp > 0 else 0
    X1 = m1.X[sel]
    hist = np.empty((n_max + 1, len(sel), 3), dtype=np.float32)
    hist[0] = m1.state.P[sel] - X1
    walls = np.zeros(n_max)
    k = 0
    status = "ok"
    tolF, tolV = m1.options.equilibrium_force_tol, m1.options.equilibrium_motion_tol
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            while k < n_max:
                f = F * min(1.0, (k + 1) / n_ramp) if n_ramp else F
                t1 = time.perf_counter()
                m1.step(force=f * d_hat)
                walls[k] = time.perf_counter() - t1
                k += 1
                hist[k] = m1.state.P[sel] - X1
                if k % 10 == 0 and f == F and equilibrium_reached(
                        m1.state.R, m1.state.V, dt, m1.mech_free, F, m1.L_bar, tolF, tolV):
                    break
            else:
                status = "no_equilibrium"
        except Exception as exc:  # StabilityError and the like: reported, not raised
            status, k = f"unstable: {type(exc).__name__}", max(k, 1)
    u = hist[: k + 1].astype(np.float64)
    e = np.sqrt(np.mean(np.sum((u - setting.ref1[None]) ** 2, axis=2), axis=1)) / setting.s
    d = np.sqrt(np.mean(np.sum((u - u[-1][None]) ** 2, axis=2), axis=1)) / setting.s
    cum = np.r_[0.0, np.cumsum(walls[:k])]
    return {"status": status, "e_pre": e_pre, "e_stale": float(e[0]), "e_post": float(e[-1]),
            "dist": d, "errors": e, "cum": cum, "t_rebuild": t_rebuild, "n_steps": k,
            "U_post": m1.state.P[sel] - X1,
            "time_step": float(np.median(walls[:k])) if k else np.nan}


def _with_heat(cm, old):
    """The model of ``cm`` with the steady heat solve of ``old`` (same mesh, supports and
    conductivity: its factorisation holds)."""
    from heatsim.model import HeatAnalogyModel

    if cm.closure == "M":
        return cm.model()
    return HeatAnalogyModel(cm.mesh, cm.supports, cm.contact, cm.params, cm.options,
                            heat_solve=old.heat)


def adapt_fem(setting: Setting) -> dict:
    """An FEM model: the answer before, then redo what the change invalidated and update
    (the keys of :func:`adapt_surface`; two "steps": the stale answer and the update)."""
    from experiments.run.build import build_contact, build_mesh
    from experiments.run.references import fem_problem
    from experiments.studies.pareto.fem_models import fem_model

    scene, kind = setting.scene, setting.kind
    model = fem_model(scene["study.model"], scene)
    p0 = fem_problem(scene, setting.mesh, setting.contact)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.setup(p0)
        U0 = model.update(p0)
        e_pre = setting.errors_before(U0[: setting.mesh.n_nodes])
        t0 = time.perf_counter()
        if kind == "cut":
            p1, _ = cut_problem(p0, setting.mesh, setting.removed,
                                scene["study.change_cut_layers"])
            model.setup(p1)
        elif kind == "stiffness":
            p1 = fem_problem(setting.after, setting.mesh, setting.contact)
            model.setup(p1, warm=True)
        else:
            mesh1 = build_mesh(setting.after)
            p1 = fem_problem(setting.after, mesh1, build_contact(setting.after, mesh1))
            model.new_contact(p1)
        t1 = time.perf_counter()
        U1 = model.update(p1)
        t_update = time.perf_counter() - t1
    t_rebuild = t1 - t0
    U1n = np.asarray(U1)[setting.fem_ids[setting.nodes]]
    U0n = np.asarray(U0)[setting.nodes]
    e_stale, e_post = setting.errors_after(U0n), setting.errors_after(U1n)
    return {"status": "ok", "e_pre": e_pre, "e_stale": e_stale, "e_post": e_post,
            "dist": np.array([_rms(U0n, U1n, setting.s), 0.0]),
            "errors": np.array([e_stale, e_post]), "cum": np.array([0.0, t_update]),
            "U_post": U1n,
            "t_rebuild": t_rebuild, "n_steps": 1, "time_step": t_update}


def run_invalidation(scene) -> RunResult:
    """The run function of ``study.kind = "invalidation"``: ``metric.invalidation.*``
    (e_pre, e_stale, e_post, n_steps, accurate_steps), ``time.first_accurate``,
    ``time.within``, ``time.rebuild``, ``time.step`` (s); status ok, no_equilibrium or
    unstable."""
    setting = Setting(scene)
    r = adapt_surface(setting) if scene["study.model"] == "surface" else adapt_fem(setting)
    band, limit = scene["study.accurate_band"], scene["study.accurate_error"]
    k = settle_index(r["dist"], band * r["e_post"])
    k_abs = settle_index(r["errors"], limit)
    n = len(r["cum"])
    def at(i):  # the wall time from the change to update i (update 0: the stale state)
        return float(r["t_rebuild"] + r["cum"][i]) if i > 0 else 0.0
    row = {"status": r["status"] if r["status"] == "ok" or r["status"] == "no_equilibrium"
           else "unstable", "message": r["status"] if r["status"] != "ok" else "",
           "metric.invalidation.e_pre": r["e_pre"], "metric.invalidation.e_stale": r["e_stale"],
           "metric.invalidation.e_post": r["e_post"], "metric.invalidation.n_steps": r["n_steps"],
           "metric.invalidation.accurate_steps": k,
           "time.first_accurate": at(k) if k < n else np.nan,
           "time.within": at(k_abs) if k_abs < n else np.nan,
           "time.rebuild": r["t_rebuild"], "time.step": r["time_step"],
           "time.reference_before": setting.ref_wall[0],
           "time.reference_after": setting.ref_wall[1]}
    return RunResult(row, empty_curves(), {})
