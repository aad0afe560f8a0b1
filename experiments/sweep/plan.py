"""The order in which several sweeps run: calibration dependencies first, longest first.

A sweep *needs* another when one of its scenes names, with ``model.calibration``, a
calibration record that the other's runs write (a study's ``provides``, written by its
finishing step): it may start only once that sweep has finished, finishing step included. A
sweep naming a record it writes itself needs nothing for it; a record no sweep writes is
looked up where it is (it needs nothing either).

Priority (:func:`plan_sweeps`): the sweeps of a calibration chain (those that provide records
to another and those that need them) go before all others; among each group the one with the
longest *critical path* first: its own ``cost`` (experiments.sweep.sweep: the estimated run
time of the sweep on one core) plus the longest critical path of the sweeps that need it, so
a calibration whose dependant is long goes first; ties keep the given order. The plan's order
is topological (a sweep after the sweeps it needs): run one after the other in that order, or
concurrently with each sweep's rank as its priority on a shared executor
(experiments.sweep.many). The order changes no result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from experiments.errors import SceneError
from experiments.sweep.driver import pending_records
from experiments.sweep.sweep import Sweep

__all__ = ["Plan", "plan_sweeps", "records_named"]


@dataclass(frozen=True)
class Plan:
    """sweeps : in the order to submit them (topological, highest priority first);
    needs : {sweep name: names of the sweeps it waits for}; priority : {sweep name: float},
    higher first (the rank in ``sweeps``); critical_path : {sweep name: seconds}."""

    sweeps: tuple[Sweep, ...]
    needs: dict
    priority: dict
    critical_path: dict


def records_named(sweep: Sweep) -> set[str]:
    """The calibration records the scenes of ``sweep`` name with ``model.calibration``."""
    return {sc["model.calibration"] for sc in sweep.scenes if sc["model.calibration"]}


def plan_sweeps(sweeps: Sequence[Sweep]) -> Plan:
    """The :class:`Plan` of ``sweeps`` (unique names); SceneError naming the sweeps when two
    need each other's records (a cycle)."""
    names = [sw.name for sw in sweeps]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SceneError(f"two of the sweeps and scenes to run are named {dup[0]!r}")
    by_name = {sw.name: sw for sw in sweeps}
    provides = {sw.name: set(pending_records([sw])) for sw in sweeps}
    needs = {sw.name: frozenset(p for p in names if p != sw.name
                                and records_named(sw) & provides[p]) for sw in sweeps}
    needed_by = {n: [m for m in names if n in needs[m]] for n in names}
    path: dict[str, float] = {}

    def critical(n: str, trail: tuple[str, ...] = ()) -> float:
        if n in trail:
            cycle = " -> ".join(trail[trail.index(n):] + (n,))
            raise SceneError(f"sweeps need each other's calibration records: {cycle}")
        if n not in path:
            path[n] = by_name[n].cost + max((critical(m, trail + (n,)) for m in needed_by[n]),
                                            default=0.0)
        return path[n]

    chain = {n for n in names if needs[n] or needed_by[n]}
    rank = sorted(names, key=lambda n: (n not in chain, -critical(n), names.index(n)))
    order: list[str] = []
    while len(order) < len(names):  # topological, by rank among the ready ones
        ready = next(n for n in rank if n not in order and needs[n] <= set(order))
        order.append(ready)
    priority = {n: float(len(order) - i) for i, n in enumerate(order)}
    return Plan(tuple(by_name[n] for n in order), needs, priority, path)
