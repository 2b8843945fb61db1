"""A calibration's outputs: calibration.json, calibration.md (every verdict computed from the fit), the
residuals figure, fitted.toml (the fitted parameters, loadable with --params or as a preset) and a copy of
the TARGETS file with its series, so that the folder holds all it takes to rerun the fit. Hypotheses
compared: each one's fit in hypotheses/NAME/, and at the top the comparison and the supported one's fit."""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w

from purcell_twin.calibration.residuals import PENALTY_SIGMA
from purcell_twin.calibration.spec import PLANT_PATHS, TargetsSpec
from purcell_twin.output import figures, outputs
from purcell_twin.settings import config

FITTED, REPORT, SUMMARY, TARGETS = "fitted.toml", "calibration.md", "calibration.json", "targets.toml"
HYPOTHESES = "hypotheses"  # the folder of each hypothesis's own fit
WITHIN_SIGMA = 2.0  # a prediction "agrees" with its measurement within this many uncertainties


def fitted_table(spec: TargetsSpec, overrides: dict) -> dict:
    """The fitted parameter set as overrides of the defaults: the preset's, the TARGETS' base, the plant it was
    fitted on (for the commands its experiments ran) and the fitted values."""
    plant = {PLANT_PATHS[e.command]: spec.plant for e in spec.experiments} if spec.plant else {}
    return config.nest({**config.flatten(config.preset_table(spec.preset)), **spec.base, **plant, **overrides})


def fitted_text(spec: TargetsSpec, summary: dict) -> str:
    lines = [
        f"# Fitted by `purcell-twin calibrate {Path(spec.file).name}` (status {summary['status']}"
        + (f", hypothesis {summary['hypothesis']}" if "hypothesis" in summary else "")
        + "):",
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
            (row["name"], t["metric"], t["residual_after"], relative_miss(t))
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
            line += "; missed: " + ", ".join(f"{n} {m} ({r:+.1f} sigma{off})" for n, m, r, off in missed)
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


def relative_miss(target: dict) -> str:
    """How far the fitted model misses a measurement, as a share of it (``, 22 % below``), where it has one."""
    if target["after"] is None or target["measured"] == 0:
        return ""
    share = target["after"] / target["measured"] - 1.0
    return f", {abs(share):.0%} {'above' if share > 0 else 'below'}"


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


def _write_fit(spec: TargetsSpec, summary: dict, folder: outputs.RunFolder, under: str = "", head: str = "") -> Path:
    """One fit's fitted.toml, calibration.json, figure and calibration.md (after ``head``), in ``under``."""
    folder.write_text(under + FITTED, fitted_text(spec, summary))
    folder.write_json(under + SUMMARY, summary)
    if summary["experiments"]:
        path = folder.file(under + "figures/residuals.png")
        folder.record(figures.calibration_residuals(summary["experiments"], path))
    return folder.write_text(under + REPORT, head + markdown(spec, summary))


def write_report(spec: TargetsSpec, summary: dict, folder: outputs.RunFolder) -> Path:
    """Every output of a calibration; the report's path."""
    copy_inputs(spec, folder)
    return _write_fit(spec, summary, folder)


def write_comparison(spec: TargetsSpec, comparison: dict, fits: dict, folder: outputs.RunFolder) -> Path:
    """Every output of hypotheses compared: each fit in hypotheses/NAME/, and at the top the comparison with
    the supported hypothesis's fit (or, none ranked, the first fitted), its fitted.toml the folder's."""
    copy_inputs(spec, folder)
    by_name = {h.name: h for h in spec.hypotheses}
    for name, fit in fits.items():
        _write_fit(spec.under(by_name[name]), fit, folder, f"{HYPOTHESES}/{name}/")
    shown = comparison["supported"] or next(iter(fits))
    summary = {**fits[shown], "comparison": comparison}
    head = comparison_markdown(spec, comparison, fits)
    body = markdown(spec.under(by_name[shown]), summary).replace("\n## ", "\n### ").partition("\n")[2]
    title = "supported" if comparison["supported"] else "first fitted (none ranked)"
    return _write_fit(
        spec.under(by_name[shown]), summary, folder, "", head + f"\n## The {title} hypothesis: {shown}\n{body}"
    )


def comparison_markdown(spec: TargetsSpec, comparison: dict, fits: dict) -> str:
    """The comparison's verdicts (computed) and its tables: the criteria, the fitted values, the predictions."""
    rows = comparison["hypotheses"]
    names = [r["name"] for r in rows]
    fitted = [r for r in rows if "chi2" in r]
    n = fitted[0]["residuals"] if fitted else 0
    md = [
        f"# Calibration: {Path(spec.file).name}, {len(rows)} hypotheses compared",
        "",
        f"Status **{comparison['status']}**; {sum(f['evaluations'] for f in fits.values())} model evaluations in "
        f"{comparison['wall_time_s']:.0f} s. Each hypothesis (its free parameters added to the common ones) is "
        f"fitted over the same experiments ({n} residuals) and ranked by BIC = chi2 + k ln n, k its free "
        "parameters; a difference of BIC is read on Kass and Raftery's scale. Each fit's own report is in "
        f"`{HYPOTHESES}/NAME/`.",
        "",
        *_comparison_verdicts(comparison),
        "",
        "| hypothesis | free parameters | k | chi2 | AIC | BIC | delta BIC | held-out chi2 | status |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "chi2" not in r:
            md.append(f"| {r['name']} | {len(r['free'])} | | | | | | | {r['status']} |")
            continue
        held = "-" if r["held_out_chi2"] is None else f"{r['held_out_chi2']:.3g} ({r['held_out_evaluated']})"
        md.append(
            f"| {r['name']} | {', '.join(f'`{f}`' for f in r['free'])} | {r['parameters']} | {r['chi2']:.3g} | "
            f"{r['aic']:.3g} | {r['bic']:.3g} | {_num(r.get('delta_bic'), 3)} | {held} | {r['status']} |"
        )
    paths = list(dict.fromkeys(p for r in rows for p in r["free"]))
    md += ["", "Fitted values (standard deviation, or why it has none):", ""]
    md += ["| parameter | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for path in paths:
        cells = []
        for name in names:
            entry = next((f for f in fits.get(name, {}).get("free", []) if f["path"] == path), None)
            cells.append("-" if entry is None else f"{entry['fitted']:.4g} ({_sd(entry, 2)})")
        md.append(f"| `{path}` | " + " | ".join(cells) + " |")
    predictions = _predictions(fits, names)
    if predictions:
        md += ["", "Targets, measured and as each fit gives them (residual in sigma); held-out ones are predictions:"]
        md += ["", "| experiment | metric | measured | " + " | ".join(names) + " |"]
        md.append("|---" * (len(names) + 3) + "|")
        md += predictions
    return "\n".join(md) + "\n"


def _predictions(fits: dict, names: list[str]) -> list[str]:
    """One row per target of every experiment: the measurement and each fit's value with its residual."""
    first = next(iter(fits.values()), None)
    if first is None:
        return []
    lines = []
    for k, row in enumerate(first["experiments"]):
        for j, t in enumerate(row["targets"]):
            cells = []
            for name in names:
                fit = fits.get(name)
                other = None if fit is None else fit["experiments"][k]["targets"][j]
                cells.append(
                    "-"
                    if other is None or other["after"] is None
                    else f"{other['after']:.3g} ({other['residual_after']:+.1f})"
                )
            shown = f"{row['name']} (held out)" if row["held_out"] else row["name"]
            lines.append(
                f"| {shown} | {t['metric']} | {t['measured']:.3g} ± {t['sigma']:.2g} | " + " | ".join(cells) + " |"
            )
    return lines


def ranked(comparison: dict) -> list[dict]:
    """The ranked hypotheses' rows of a comparison, best BIC first."""
    return sorted((r for r in comparison["hypotheses"] if "delta_bic" in r), key=lambda r: r["bic"])


def held_out_comparable(comparison: dict) -> list[dict]:
    """The ranked hypotheses (best BIC first) whose every held-out prediction was evaluated: those the held-out
    predictions can compare."""
    return [
        r
        for r in ranked(comparison)
        if r["held_out_chi2"] is not None and r["held_out_evaluated"] == r["held_out_targets"]
    ]


def held_out_favourite(comparison: dict) -> str | None:
    """The hypothesis whose held-out predictions miss least (chi2), of those they can compare; None if none."""
    held = held_out_comparable(comparison)
    return min(held, key=lambda r: r["held_out_chi2"])["name"] if held else None


def _comparison_verdicts(comparison: dict) -> list[str]:
    """Which hypothesis the data support and by how much, and whether the held-out predictions agree."""
    rows = {r["name"]: r for r in comparison["hypotheses"]}
    lines = []
    supported = comparison["supported"]
    if supported is None:
        lines.append("- No hypothesis was fitted to the end: none is supported.")
    elif comparison["delta_bic_to_next"] is None:
        lines.append(f"- Only **{supported}** was fitted to the end: the data cannot be compared.")
    else:
        top, runner_up = ranked(comparison)[:2]
        lines.append(
            f"- The data support **{supported}** (BIC {top['bic']:.3g}): {comparison['delta_bic_to_next']:.3g} "
            f"below the next, {runner_up['name']}, which is {comparison['evidence']} evidence on Kass and Raftery's "
            "scale."
        )
        held, favourite = held_out_comparable(comparison), held_out_favourite(comparison)
        if held:
            shown = ", ".join(f"{r['name']} {r['held_out_chi2']:.3g}" for r in held)
            agree = "agree" if favourite == supported else f"disagree: they favour {favourite}"
            lines.append(
                f"- The held-out predictions (chi2 over {held[0]['held_out_targets']} target(s): {shown}) {agree}."
            )
    if comparison["not_ranked"]:
        shown = ", ".join(f"{n} ({rows[n]['status']})" for n in comparison["not_ranked"])
        lines.append(f"- Not ranked (the fit did not end on its own terms): {shown}.")
    return lines


def describe_comparison(comparison: dict, report: Path) -> str:
    """The result line of hypotheses compared."""
    ranked = ", ".join(
        f"{r['name']} (BIC {r['bic']:.3g})" if "delta_bic" in r else f"{r['name']} ({r['status']})"
        for r in comparison["hypotheses"]
    )
    if comparison["supported"] is None:
        verdict = "none supported"
    elif comparison["delta_bic_to_next"] is None:
        verdict = f"only {comparison['supported']} ranked, nothing to compare it with"
    else:
        verdict = f"the data support {comparison['supported']} by {comparison['delta_bic_to_next']:.3g} of BIC"
    return f"calibration {comparison['status']}: hypotheses {ranked}; {verdict}; report {report}"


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
