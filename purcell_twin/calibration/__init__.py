"""Calibration: parameters fitted to measured experiments, and the fit's report."""
