"""A calibration's outputs: calibration.json, calibration.md (every verdict computed from the fit), the
residuals figure, fitted.toml (the fitted parameters, loadable with --params or as a preset) and a copy of
the TARGETS file with its series, so that the folder holds all it takes to rerun the fit."""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w

from purcell_twin.calibration.residuals import PENALTY_SIGMA
from purcell_twin.calibration.spec import PLANT_PATHS, TargetsSpec
from purcell_twin.output import figures, outputs
from purcell_twin.settings import config

FITTED, REPORT, SUMMARY, TARGETS = "fitted.toml", "calibration.md", "calibration.json", "targets.toml"
WITHIN_SIGMA = 2.0  # a prediction "agrees" with its measurement within this many uncertainties


def fitted_table(spec: TargetsSpec, overrides: dict) -> dict:
    """The fitted parameter set as overrides of the defaults: the preset's, the TARGETS' base, the plant it was
    fitted on (for the commands its experiments ran) and the fitted values."""
    plant = {PLANT_PATHS[e.command]: spec.plant for e in spec.experiments} if spec.plant else {}
    return config.nest({**config.flatten(config.preset_table(spec.preset)), **spec.base, **plant, **overrides})


def fitted_text(spec: TargetsSpec, summary: dict) -> str:
    lines = [
        f"# Fitted by `purcell-twin calibrate {Path(spec.file).name}` (status {summary['status']}):",
        f"# preset {spec.preset}, the base overrides and the fitted values. Use with --params FILE,",
        "# or copy into twin/presets/ as a preset of its own.",
    ]
    for f in summary["free"]:
        sd = f"({f['sd_reason']})" if f["sd"] is None else f"+- {_num(f['sd'], 3)}"
        unit = "" if f["unit"] == "-" else f" {f['unit']}"
        lines.append(f"# {f['path']} = {f['fitted']:.6g}{unit} {sd}")
    return "\n".join(lines) + "\n" + tomli_w.dumps(fitted_table(spec, summary["fitted_overrides"]))


def _num(value, digits: int = 4) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}g}"


def _sd(free: dict, digits: int) -> str:
    """A fitted parameter's standard deviation, else why it has none in a word or two: the head of its
    ``sd_reason`` (``unidentified``, ``no uncertainty``)."""
    return _num(free["sd"], digits) if free["sd"] is not None else free["sd_reason"].partition(":")[0]


def _verdicts(summary: dict) -> list[str]:
    """Conclusions computed from the fit: identifiability, bounds reached, targets met, held-out predictions."""
    lines = []
    ident = summary.get("identifiability")
    if ident and ident["unidentified"]:
        for name in ident["unused"]:
            lines.append(f"- **Warning**: the targets do not depend on `{name}`; it is not identified.")
        for weak in ident["weak_combinations"]:
            names = ", ".join(f"`{n}`" for n in weak["parameters"])
            lines.append(
                f"- **Warning**: {names} enter the targets only in a combination (singular value "
                f"{weak['singular_value']:.1e} of the normalised Jacobian); they are not identified separately."
            )
    for f in summary["free"]:
        if f["at_bound"]:
            lines.append(
                f"- `{f['path']}` ended at a bound ({f['fitted']:.4g} {f['unit']}): the range may be too narrow."
            )
    for held in (False, True):
        residuals = [
            (row["name"], t["metric"], t["residual_after"])
            for row in summary["experiments"]
            if row["held_out"] == held
            for t in row["targets"]
        ]
        known = [r for r in residuals if r[2] is not None]
        if not residuals:
            continue
        within = [r for r in known if abs(r[2]) <= WITHIN_SIGMA]
        what = "Held-out predictions" if held else "Fitted targets"
        line = f"- {what}: {len(within)} of {len(residuals)} within {WITHIN_SIGMA:g} sigma of their measurement"
        missed = sorted((r for r in known if abs(r[2]) > WITHIN_SIGMA), key=lambda r: -abs(r[2]))
        if missed:
            line += "; missed: " + ", ".join(f"{n} {m} ({r:+.1f} sigma)" for n, m, r in missed)
        if len(known) < len(residuals):
            line += f"; {len(residuals) - len(known)} not evaluated (run failed or fit stopped)"
        lines.append(line + ".")
    if summary["failed_evaluations"]:
        first = summary["failed_evaluations"][0]
        lines.append(
            f"- {len(summary['failed_evaluations'])} model evaluations failed (counted as {PENALTY_SIGMA:g}-sigma "
            f"residuals); the first: {first['experiment']} at {first['at']}: {first['error']}."
        )
    return lines


def markdown(spec: TargetsSpec, summary: dict) -> str:
    chi2 = summary.get("chi2_per_dof")
    md = [
        f"# Calibration: {Path(spec.file).name}",
        "",
        f"Status **{summary['status']}** ({summary['message']}). Preset `{spec.preset}`, plant "
        f"{spec.plant or 'as each experiment sets it'}, loss {spec.loss}; {summary['evaluations']} model evaluations "
        f"in {summary['wall_time_s']:.1f} s on {summary['workers']} worker(s). Cost (half the sum of squared "
        f"residuals in units of their uncertainties) {summary['cost_start']:.4g} at the start, "
        f"{_num(summary['cost_fitted'])} fitted, over {summary['residuals_fitted_on']} residuals"
        + (f"; chi-square per degree of freedom {chi2:.3g}." if chi2 is not None else "."),
        "",
        *_verdicts(summary),
        "",
        "## Fitted parameters",
        "",
        "Standard deviations from the Jacobian at the fit, (J^T J)^-1 scaled by the chi-square per degree of "
        "freedom (when there are more residuals than parameters).",
        "",
        "| parameter | unit | start | fitted | sd | bounds |",
        "|---|---|---|---|---|---|",
    ]
    for f in summary["free"]:
        md.append(
            f"| `{f['path']}` | {f['unit']} | {f['start']:.4g} | {f['fitted']:.4g} | {_sd(f, 2)} | "
            f"[{f['low']:.4g}, {f['high']:.4g}] |"
        )
    if summary.get("correlation") and len(summary["free"]) > 1:
        names = [f["path"] for f in summary["free"]]
        md += ["", "Correlations:", "", "| | " + " | ".join(f"`{n}`" for n in names) + " |"]
        md.append("|---" * (len(names) + 1) + "|")
        for name, row in zip(names, summary["correlation"]):
            md.append(f"| `{name}` | " + " | ".join(_num(c, 2) for c in row) + " |")
    md += [
        "",
        "## Experiments",
        "",
        "Residual: (model - measured) / sigma. Held-out experiments were not fitted: theirs are predictions.",
        "",
        "| experiment | metric | measured | sigma | start | fitted | residual start | residual fitted |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in summary["experiments"]:
        name = f"{row['name']} (held out)" if row["held_out"] else row["name"]
        for t in row["targets"]:
            metric = f"\\|{t['metric']}\\|" if t["magnitude"] else t["metric"]
            md.append(
                f"| {name} | {metric} | {t['measured']:.4g} | {t['sigma']:.3g} | {_num(t['before'])} | "
                f"{_num(t['after'])} | {_num(t['residual_before'], 3)} | {_num(t['residual_after'], 3)} |"
            )
        if "series" in row:
            s = row["series"]
            md.append(
                f"| {name} | series ({s['samples']} poses) | {Path(s['file']).name} | | | | "
                f"RMS {_num(s['rms_residual_before'], 3)} | RMS {_num(s['rms_residual_after'], 3)} |"
            )
    md += ["", "![](figures/residuals.png)", ""]
    return "\n".join(md)


def copy_inputs(spec: TargetsSpec, folder: outputs.RunFolder) -> None:
    """The TARGETS as used, its series copied to series/EXPERIMENT.csv and named there (comments are lost)."""
    table = tomllib.loads(spec.source)
    for e in spec.experiments:
        if e.series is not None:
            copy = f"series/{e.name}.csv"
            folder.write_bytes(copy, Path(e.series.file).read_bytes())
            table["experiments"][e.name]["series"]["file"] = copy
    header = f"# {spec.file} as used by purcell-twin calibrate; its series copied beside it.\n"
    folder.write_text(TARGETS, header + tomli_w.dumps(table))


def write_report(spec: TargetsSpec, summary: dict, folder: outputs.RunFolder) -> Path:
    """Every output of a calibration; the report's path."""
    copy_inputs(spec, folder)
    folder.write_text(FITTED, fitted_text(spec, summary))
    folder.write_json(SUMMARY, summary)
    if summary["experiments"]:
        folder.record(figures.calibration_residuals(summary["experiments"], folder.file("figures/residuals.png")))
    return folder.write_text(REPORT, markdown(spec, summary))


def describe(summary: dict, report: Path) -> str:
    """The result line of a calibration."""
    fitted = ", ".join(
        f"{f['path']} = {f['fitted']:.4g}" + (f" ({_sd(f, 2)})" if f["sd"] is None else f" +- {_num(f['sd'], 2)}")
        for f in summary["free"]
    )
    return (
        f"calibration {summary['status']}: {fitted}; cost {summary['cost_start']:.4g} -> "
        f"{_num(summary['cost_fitted'])} in {summary['evaluations']} evaluations; report {report}"
    )
