"""Compiled (numba) kernels of heatsim; each has a plain-numpy twin that gives the same result."""
