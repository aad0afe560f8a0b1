"""Calibration of the surface models' free parameters against an FEM reference."""
