"""The purcell-twin application: the command line, runs of gaits, motors and paths, the twin against the model, the paper reproduced, outputs, figures and rerun recordings."""
