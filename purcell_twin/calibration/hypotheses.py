"""Hypotheses compared: each named set of free parameters fitted over the same experiments, then ranked by the
Bayesian information criterion of its fit, with its held-out predictions beside it."""

from __future__ import annotations

import math
import time

from purcell_twin.calibration.fit import calibrate
from purcell_twin.calibration.spec import TargetsSpec
from twin.errors import stop_status
from twin.stop import StopToken

# Kass and Raftery (1995), on twice the log Bayes factor, which a difference of BIC approximates: below 2 "not worth
# more than a bare mention", 2-6 "positive", 6-10 "strong", above 10 "very strong"
EVIDENCE = ((2.0, "not worth more than a bare mention"), (6.0, "positive"), (10.0, "strong"))
STRONGEST = "very strong"
RANKED = ("completed", "stopped")  # fits that ended on the optimiser's own terms; a fit cut short is not ranked


def evidence(delta_bic: float) -> str:
    """The strength of the evidence a BIC difference gives, in Kass and Raftery's words."""
    return next((words for bound, words in EVIDENCE if delta_bic < bound), STRONGEST)


def criteria(summary: dict) -> dict:
    """A fit's chi-square (the sum of its squared residuals in units of their uncertainties over the fitted-on
    experiments), its number of free parameters k and of residuals n, AIC = chi2 + 2k and BIC = chi2 + k ln n
    (each up to the same constant for every hypothesis: the measurements' own likelihood), and the chi-square of
    its held-out predictions, with how many of them were evaluated."""
    chi2 = 2.0 * summary["cost_fitted"]
    k, n = len(summary["free"]), summary["residuals_fitted_on"]
    held = [t for row in summary["experiments"] if row["held_out"] for t in row["targets"]]
    known = [t["residual_after"] for t in held if t["residual_after"] is not None]
    return {
        "chi2": chi2,
        "parameters": k,
        "residuals": n,
        "aic": chi2 + 2 * k,
        "bic": chi2 + k * math.log(n),
        "held_out_chi2": sum(r * r for r in known) if known else None,
        "held_out_evaluated": len(known),
        "held_out_targets": len(held),
    }


def compare(spec: TargetsSpec, workers: int, stop: StopToken | None = None) -> tuple[dict, dict]:
    """Fit every hypothesis of ``spec`` in turn; (the comparison, each hypothesis's fit summary by name). A stop
    (Ctrl-C, SIGTERM) ends the comparison there: the fits made so far are ranked, the one stopped is kept with
    its best point, the rest are not run."""
    stop = stop or StopToken()
    started = time.perf_counter()
    fits: dict[str, dict] = {}
    status = "completed"
    for hypothesis in spec.hypotheses:
        try:
            fits[hypothesis.name] = {"hypothesis": hypothesis.name, **calibrate(spec.under(hypothesis), workers, stop)}
        except KeyboardInterrupt as exc:  # before its start was evaluated: nothing to report of it
            if not fits:
                raise  # as a single fit stopped there: no report
            status = stop_status(exc)
            break
        if fits[hypothesis.name]["status"] not in RANKED:
            status = fits[hypothesis.name]["status"]
            break
    rows = []
    for hypothesis in spec.hypotheses:
        fit = fits.get(hypothesis.name)
        row: dict = {"name": hypothesis.name, "free": [f.path for f in spec.under(hypothesis).free]}
        row["status"] = "not run" if fit is None else fit["status"]
        row.update(criteria(fit) if fit is not None else {})
        rows.append(row)
    ranked = sorted((r for r in rows if r["status"] in RANKED), key=lambda r: r["bic"])
    for r in ranked:
        r["delta_bic"] = r["bic"] - ranked[0]["bic"]
    comparison = {
        "status": status,
        "criterion": "bic",
        "wall_time_s": time.perf_counter() - started,
        "hypotheses": rows,
        "supported": ranked[0]["name"] if ranked else None,
        "delta_bic_to_next": ranked[1]["delta_bic"] if len(ranked) > 1 else None,
        "evidence": evidence(ranked[1]["delta_bic"]) if len(ranked) > 1 else None,
        "not_ranked": [r["name"] for r in rows if r["status"] not in RANKED],
    }
    return comparison, fits
