"""Gait optimisation: a gait family searched on a plant for speed or cost of transport under limits."""
