"""Studies: what a run can compute besides a plain scene (``study.kind``: the Study type in
``study``, the list of them in ``kinds``; the speed-against-error study in ``pareto/``), the
golden regression checks (``golden``) and the benchmarks (``bench``, ``bench_common``,
``bench_scaling``, ``bench_haptic``). This file imports nothing."""
