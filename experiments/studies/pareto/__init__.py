"""The speed-against-error study (docs/SPEED_VS_ERROR.md): a sweep of ``study.kind =
"pareto"`` runs (experiments/sweeps/pareto.toml), measured by :mod:`.measure`, summarised by
:mod:`.tables` in the finishing step of :mod:`.study`."""
