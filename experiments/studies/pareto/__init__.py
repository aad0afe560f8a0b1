"""The speed-against-error study (docs/SPEED_VS_ERROR.md): a sweep of ``study.kind =
"pareto"`` runs (experiments/sweeps/pareto.toml), measured by :mod:`.measure` (surface models
:mod:`.surface`, FEM configurations :mod:`.fem` with the models of :mod:`.fem_models`),
summarised by :mod:`.tables` in the finishing step of :mod:`.study`; and the invalidation
study (``study.kind = "invalidation"``, experiments/sweeps/pareto_invalidation.toml): the
time to the first accurate update after a change (:mod:`.changes`) that invalidates a
precomputation, measured by :mod:`.invalidation`, tabulated by :mod:`.invalidation_study`."""
