"""The small TARGETS file the tests fit: one analytic gait's displacement over two cycles (0.076 m at C_D = 2.4),
C_D free (about 0.2 s a fit)."""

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
metrics."total.dx_m" = { value = 0.076, sigma = 0.005, abs = true }
"""
