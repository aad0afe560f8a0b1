"""Calibration of the surface models' free parameters against FEM (SVK by default), as a study
(``study.kind = "calibration"``): the records scenes name (``records``), the quasi-static
staircase (``staircase``), the FEM targets (``target``), load cases (``cases``), the model of a
case (``case_model``), the fit (``fit``), the study's run and finishing step (``study``) and
``heatsim calibrate`` (``command``). This file imports nothing."""
