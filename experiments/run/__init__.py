"""One run: a scene built into heatsim and reference_fem objects, simulated and measured."""
