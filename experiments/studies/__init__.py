"""Studies built on the runner: the speed-against-error (Pareto) study, the golden regression
checks and the benchmarks."""
