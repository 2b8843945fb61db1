"""Sweeps: a command over a design of parameters, on a local pool or a dask cluster."""
