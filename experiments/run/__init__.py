"""One run: a scene built into heatsim and reference_fem objects (``build``, ``references``,
``fem_cache``), simulated and measured (``simulate``, ``metrics``), the worker wrapper and the
run function chosen by ``study.kind`` (``runner``), what a run returns (``result``) and where it
finds calibration records and cached FEM solves (``context``). This file imports nothing."""
