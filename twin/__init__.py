"""purcell-twin: MuJoCo digital twin and analytic model of a motor-driven Purcell three-link swimmer."""
