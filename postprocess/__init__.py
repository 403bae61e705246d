"""Metrics, result files (CSV, JSON, NPZ, VTU/PVD) and plots. Never imports DOLFINx."""
