"""Scenes, the command line, sweeps and benchmarks of gyrorod."""
