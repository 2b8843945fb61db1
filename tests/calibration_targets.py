"""The small TARGETS file the tests fit: one analytic gait's steady displacement, C_D free (about 0.2 s a fit)."""

ONE_PARAMETER = """preset = "symmetric"
plant = "analytic"
[base]
"gait.cycles" = 2
[free."hydro.C_D"]
low = 1.0
high = 3.0
start = 2.0
[experiments.square]
command = "gait"
metrics."steady.dx_per_cycle_m" = { value = 0.05, sigma = 0.005, abs = true }
"""
