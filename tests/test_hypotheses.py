"""calibrate with hypotheses: the one that made the data is supported by its information criterion, with
its held-out prediction; a stop in a later hypothesis keeps the earlier ones ranked; bad hypotheses are one
line naming the entry."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from purcell_twin import cli
from purcell_twin.calibration import fit as calibration
from purcell_twin.calibration.hypotheses import evidence
from purcell_twin.settings import config

# made by the analytic model at C_D = 2.4, C_A = 1 (the preset's): two cycles at two amplitudes, to 5e-4 m
TWO_HYPOTHESES = """preset = "symmetric"
plant = "analytic"
[base]
"gait.cycles" = 2
[hypotheses.drag]
free."hydro.C_D" = { low = 1.0, high = 3.0, start = 2.0 }
[hypotheses.added-mass]
free."hydro.C_A" = { low = 0.5, high = 1.5, start = 1.0 }
[experiments.small]
command = "gait"
set = { "gait.amplitude_rad" = 0.6 }
metrics."total.dx_m" = { value = 0.04856, sigma = 0.0005, abs = true }
[experiments.large]
command = "gait"
set = { "gait.amplitude_rad" = 1.2 }
metrics."total.dx_m" = { value = 0.10271, sigma = 0.0005, abs = true }
[experiments.large-drift]
command = "gait"
held_out = true
set = { "gait.amplitude_rad" = 1.2 }
metrics."total.dy_m" = { value = 0.02183, sigma = 0.0005 }
"""


def written(folder: Path, text: str = TWO_HYPOTHESES) -> Path:
    path = folder / "targets.toml"
    path.write_text(text)
    return path


def test_the_hypothesis_that_made_the_data_is_supported(tmp_path, capsys):
    """Drag fits both distances (chi2 ~ 0); the added mass cannot (its best is at its bound, chi2 in the
    hundreds): BIC = chi2 + k ln n picks drag by far more than 10, 'very strong'; the held-out drift agrees.
    The folder's fitted.toml is drag's (C_D = 2.4 to the data's 1e-3), each hypothesis has its own fit."""
    out = tmp_path / "out"
    assert cli.main(["calibrate", str(written(tmp_path)), "--out", str(out), "--workers", "1"]) == 0
    assert "the data support drag by" in capsys.readouterr().out
    summary = json.loads((out / "calibration.json").read_text())
    comparison = summary["comparison"]
    assert summary["hypothesis"] == comparison["supported"] == "drag"
    rows = {r["name"]: r for r in comparison["hypotheses"]}
    for r in rows.values():
        assert r["residuals"] == 2 and r["parameters"] == 1
        assert r["bic"] == pytest.approx(r["chi2"] + math.log(2)) and r["aic"] == pytest.approx(r["chi2"] + 2)
    assert rows["drag"]["chi2"] < 0.1 and rows["added-mass"]["chi2"] > 100
    assert comparison["delta_bic_to_next"] == pytest.approx(rows["added-mass"]["bic"] - rows["drag"]["bic"])
    assert comparison["evidence"] == "very strong"
    assert rows["drag"]["held_out_chi2"] < 1 < rows["added-mass"]["held_out_chi2"]
    assert config.load(files=[out / "fitted.toml"]).hydro.C_D == pytest.approx(2.4, abs=1e-3)
    added = json.loads((out / "hypotheses" / "added-mass" / "calibration.json").read_text())
    assert (
        config.load(files=[out / "hypotheses" / "added-mass" / "fitted.toml"]).hydro.C_A == added["free"][0]["fitted"]
    )
    report = (out / "calibration.md").read_text()
    assert "The data support **drag**" in report and "which is very strong evidence" in report
    assert "The held-out predictions" in report and "agree." in report
    assert "## The supported hypothesis: drag" in report


def test_a_stop_in_the_second_hypothesis_keeps_the_first_ranked(tmp_path, monkeypatch, capsys):
    """Ctrl-C in added-mass's fit: exit 130; drag, fitted to the end, is the only one ranked and supported,
    with no comparison to make; added-mass is reported at its best point, not ranked, and says so."""
    real = calibration.least_squares
    calls = []

    def second_stopped(fun, x0, **kwargs):
        calls.append(x0)
        if len(calls) == 2:
            fun(np.clip(x0 - 0.1, 0, 1))
            raise KeyboardInterrupt
        return real(fun, x0, **kwargs)

    monkeypatch.setattr(calibration, "least_squares", second_stopped)
    out = tmp_path / "out"
    assert cli.main(["calibrate", str(written(tmp_path)), "--out", str(out), "--workers", "1"]) == 130
    assert "only drag ranked, nothing to compare it with" in capsys.readouterr().out
    comparison = json.loads((out / "calibration.json").read_text())["comparison"]
    assert comparison["status"] == "interrupted" and comparison["supported"] == "drag"
    assert comparison["delta_bic_to_next"] is None and comparison["not_ranked"] == ["added-mass"]
    stopped = json.loads((out / "hypotheses" / "added-mass" / "calibration.json").read_text())
    assert stopped["status"] == "interrupted" and stopped["cost_fitted"] <= stopped["cost_start"]
    report = (out / "calibration.md").read_text()
    assert "Only **drag** was fitted to the end" in report and "added-mass (interrupted)" in report


BAD = [  # (what replaces what in TWO_HYPOTHESES; what the one line names)
    (
        ('[hypotheses.added-mass]\nfree."hydro.C_A" = { low = 0.5, high = 1.5, start = 1.0 }\n', ""),
        "hypotheses: name at least two",
    ),
    (
        ("[hypotheses.drag]", '[free."hydro.C_D"]\nlow = 1.0\nhigh = 3.0\nstart = 2.0\n[hypotheses.drag]'),
        "hypotheses.drag.free.hydro.C_D: is also in the common",
    ),
    (("[hypotheses.drag]\n", "[hypotheses.drag]\nbase = 1\n"), "hypotheses.drag.base: unknown entry"),
    (("[hypotheses.drag]", '[hypotheses."a b"]'), "hypotheses.a b: a hypothesis's name is letters"),
    (("low = 1.0, high = 3.0", "low = 1.0, high = 9.0"), "hypotheses.drag.free.hydro.C_D.high: 9 is outside"),
    (
        ('[hypotheses.added-mass]\nfree."hydro.C_A"', '[hypotheses.added-mass]\nfree."hydro.C_Q"'),
        "hypotheses.added-mass.free.hydro.C_Q: unknown parameter",
    ),
]


@pytest.mark.parametrize("change, message", BAD, ids=[m for _, m in BAD])
def test_bad_hypotheses_are_one_line_naming_the_entry(tmp_path, capsys, change, message):
    path = written(tmp_path, TWO_HYPOTHESES.replace(*change))
    assert TWO_HYPOTHESES.replace(*change) != TWO_HYPOTHESES
    assert cli.main(["calibrate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_a_difference_of_bic_is_read_on_kass_and_rafterys_scale():
    assert [evidence(d) for d in (0.0, 1.99, 2.0, 5.99, 6.0, 9.99, 10.0, 50.0)] == [
        "not worth more than a bare mention",
        "not worth more than a bare mention",
        "positive",
        "positive",
        "strong",
        "strong",
        "very strong",
        "very strong",
    ]
