"""The purcell-twin application: the command, runs, twin against model, the paper reproduced, outputs."""
