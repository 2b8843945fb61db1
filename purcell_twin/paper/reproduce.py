"""``purcell-twin reproduce``: the analogues of the paper's results (Figures 8, 9, 12-15, Tables 4-6),
run in parallel on the available cores, written as report.md with PNG figures, CSV tables and .rrd
recordings, each of our numbers next to the paper's where its text gives one."""

from __future__ import annotations

import csv
import io
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.gaits import PolygonGait
from controllers.primitives import candidate_gaits
from purcell_twin.output import figures, outputs
from purcell_twin.output.viewer import new_stream
from purcell_twin.runs import commands
from purcell_twin.runs.characterisation import library
from purcell_twin.runs.gait_runs import make_plant
from purcell_twin.runs.pool import run_pool
from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.stop import StopToken
from twin.trajectory import steady


@dataclass(frozen=True)
class PaperValue:
    """A number the paper's text states (its tables and most figures were lost): value or range, unit, where."""

    value: float | tuple[float, float]
    unit: str
    where: str

    def __str__(self) -> str:
        v = self.value
        shown = f"{v[0]:g}-{v[1]:g}" if isinstance(v, tuple) else f"{v:g}"
        return f"{shown} {self.unit}" if self.unit != "-" else shown


PAPER = {
    "sim_dx_per_gait_m": PaperValue(0.19, "m", "4.3: one translation primitive in simulation"),
    "sim_y_amplitude_m": PaperValue(0.12, "m", "4.1, Table 4: sawtooth oscillation, no flow"),
    "sim_final_y_drift_m": PaperValue(0.10, "m", "4.1, Figure 8b: final Y drift"),
    "flow_dx_reduction_pct": PaperValue((4.0, 22.0), "%", "4.1, Table 4: X reduction under every flow"),
    "flow_y_amplitude_max_m": PaperValue(0.152, "m", "4.1, Table 4: largest sawtooth under flow"),
    "exp_dx_per_gait_m": PaperValue(0.036, "m", "4.3: one translation primitive in the pool"),
    "exp_y_drift_m": PaperValue((0.205, 0.268), "m", "4.3: Y drift in the pool"),
    "exp_rotation_30_rad": PaperValue((5.0, 6.0), "rad", "4.2.3, Figure 12c,d: 30 rotation primitives"),
    "exp_translation_ratio": PaperValue(2.0, "-", "4.2.3: one sense of translation twice the other"),
    "exp_straight_rotations_case_1": PaperValue(4.0, "-", "4.2.4: rotation primitives on the straight path, case 1"),
    "exp_straight_rotations_case_2": PaperValue(3.0, "-", "4.2.4: rotation primitives on the straight path, case 2"),
}
SIM_DX, EXP_DX = PAPER["sim_dx_per_gait_m"], PAPER["exp_dx_per_gait_m"]
SIM_Y_AMPLITUDE, SIM_Y_DRIFT, RATIO = (
    PAPER["sim_y_amplitude_m"],
    PAPER["sim_final_y_drift_m"],
    PAPER["exp_translation_ratio"],
)


@dataclass(frozen=True)
class Setting:
    """How much to run: the full study, or a reduced one for tests."""

    gait_cycles: int = 10
    repetitions: int = 30
    directions: int = 8
    current_mps: float = 0.01
    path_length_m: float | None = None  # None: the parameter's (1.5 m)
    time_limit_s: float | None = None
    steer_paths: tuple[str, ...] = ("straight", "inclined", "combined")  # the steering section's paths
    steer_waters: tuple[float | None, ...] = (None, 0.0, 90.0, 180.0, 270.0)  # still, then currents toward these

    @classmethod
    def quick(cls) -> Setting:
        return cls(
            gait_cycles=2,
            repetitions=3,
            directions=8,
            path_length_m=0.3,
            time_limit_s=60.0,
            steer_paths=("straight",),
            steer_waters=(None, 90.0),
        )


# -- the runs of the study, by name ------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitRun:
    """The open-loop square on a model: ``analytic``, ``kelasidi`` (the analytic model with the paper's ref.
    [45] hydrodynamics) or ``twin``."""

    model: str


@dataclass(frozen=True)
class FlowRun:
    """The square on the analytic model in a current flowing toward ``angle_deg`` from world x (None: still)."""

    angle_deg: float | None


@dataclass(frozen=True)
class PrimitivesRun:
    """Each primitive repeated from rest on a plant."""

    plant: str


@dataclass(frozen=True)
class FollowRun:
    """A path followed on a plant: ``mode`` is ``case 1``, ``case 2`` or ``open loop``."""

    plant: str
    path: str
    mode: str


@dataclass(frozen=True)
class SteerRun:
    """Case 1 on the twin with ``correction`` rotate or steer, in still water (``angle_deg`` None) or a current."""

    path: str
    correction: str
    angle_deg: float | None


@dataclass(frozen=True)
class PresetRun:
    """A preset's own run for the side-by-side section: ``what`` is ``gait``, ``primitives``, ``case 1`` or
    ``case 2``."""

    preset: str
    what: str


RunKey = GaitRun | FlowRun | PrimitivesRun | FollowRun | SteerRun | PresetRun
PATHS, MODES = ("straight", "inclined", "combined"), ("case 1", "case 2", "open loop")


# -- jobs (top-level functions: they run in worker processes) ---------------------------------------------
def job_gait(params: Params, plant: str) -> dict:
    """Whole cycles of the gait on a plant (the command ``gait``): times, poses, per-cycle rows."""
    summary, traj = commands.run("gait", config.apply(params, dotted={"gait.plant": plant}))
    return {"t": traj.t, "pose": traj.pose, "per_cycle": summary["per_cycle"]}


def job_primitives(params: Params, plant_name: str, repetitions: int) -> dict:
    """The four primitives, each repeated from rest: ``translate+``/``-`` (the forward square and its
    reverse), ``rotate+``/``-`` (the bi-square that turns counter-clockwise, and its reverse); sense ->
    times and poses. The primitives are characterised once, as the follower does."""

    f = params.follow
    plant = make_plant(params, plant_name)
    lib = library(plant, f.amplitude_rad, f.period_s)
    forward = lib["translate"].gait
    assert isinstance(forward, PolygonGait)  # rotate's library: the candidate squares
    backward = next(
        g
        for n, g in candidate_gaits(f.amplitude_rad, f.period_s).items()
        if n.startswith("square") and not np.array_equal(g.corners, forward.corners)
    )
    runs = {}
    for sense, gait in (
        ("translate+", forward),
        ("translate-", backward),
        ("rotate+", lib["rotate_left"].gait),
        ("rotate-", lib["rotate_right"].gait),
    ):
        plant.reset(shape=gait.start)
        for _ in range(repetitions):
            plant.set_reference(gait)
            plant.advance(gait.period_s)
        traj = plant.trajectory()
        runs[sense] = {"t": traj.t, "pose": traj.pose}
    return runs


def job_follow(params: Params, rrd: str | None) -> dict:
    """One path-following run; its recording is written under a temporary name and renamed when whole."""
    import rerun as rr  # here: only the worker processes that record load rerun

    stream = None
    if rrd:
        stream = new_stream(Path(rrd).stem)
        stream.set_sinks(rr.FileSink(rrd + PARTIAL))
    summary, series = commands.run("follow", params, stream=stream)
    if rrd:  # the recording was flushed and closed by the run
        outputs.promote(Path(rrd + PARTIAL), Path(rrd), replace=False)
    keep = ("t", "pose", "error_m", "event_xy", "event_kind", "event_t", "path_points")
    return {"summary": summary, "series": {k: series[k] for k in keep}}


PARTIAL = ".partial"


# -- the study ------------------------------------------------------------------------------------------
def _follow_params(base: Params, plant: str, path: str, mode: str, setting: Setting) -> Params:
    dotted: dict[str, object] = {"follow.plant": plant, "follow.path": path}
    if mode == "open loop":
        dotted["follow.open_loop"] = True
    else:
        dotted["follow.threshold_m"] = {"case 1": 0.10, "case 2": 0.20}[mode]
    if setting.path_length_m:
        dotted["follow.path_length_m"] = setting.path_length_m
    if setting.time_limit_s:
        dotted["follow.time_limit_s"] = setting.time_limit_s
    return config.apply(base, dotted=dotted)


def current_angles(setting: Setting) -> list[float | None]:
    """The currents' directions, degrees from world x (None: still water first), in the report's order."""
    return [None] + [360.0 * k / setting.directions for k in range(setting.directions)]


def _current(setting: Setting, angle: float | None) -> tuple[float, float]:
    """The current's components (m/s) toward ``angle`` degrees from world x; none in still water (None)."""
    if angle is None:
        return 0.0, 0.0
    return setting.current_mps * math.cos(math.radians(angle)), setting.current_mps * math.sin(math.radians(angle))


def run_study(
    base: Params,
    out: outputs.RunFolder,
    setting: Setting,
    workers: int | None = None,
    presets: tuple[str, ...] = (),
    stop: StopToken | None = None,
) -> dict:
    """Submit every run to a process pool; the results by name, in the order submitted. Each of ``presets``
    adds its own gait (analytic), primitives (twin) and straight-path runs (twin) for the side-by-side
    section. A recording is entered in the folder's manifest when its run has written it whole."""
    gait = config.apply(
        base, dotted={"gait.kind": "square", "gait.direction": "cw", "gait.cycles": setting.gait_cycles}
    )
    jobs: dict[RunKey, tuple] = {GaitRun(plant): (job_gait, gait, plant) for plant in ("analytic", "twin")}
    jobs[GaitRun("kelasidi")] = (job_gait, config.apply(gait, table=config.preset_table("kelasidi")), "analytic")
    for angle in current_angles(setting):
        vx, vy = _current(setting, angle)
        flow = config.apply(gait, dotted={"fluid.current_x_mps": vx, "fluid.current_y_mps": vy})
        jobs[FlowRun(angle)] = (job_gait, flow, "analytic")
    for plant, recorded in (("twin", True), ("analytic", False)):  # the twin's runs stand for the experiments
        jobs[PrimitivesRun(plant)] = (job_primitives, base, plant, setting.repetitions)
        for path in PATHS:
            for mode in MODES:
                rrd = str(out.file(f"recordings/follow_{path}_{mode.replace(' ', '')}.rrd")) if recorded else None
                jobs[FollowRun(plant, path, mode)] = (
                    job_follow,
                    _follow_params(base, plant, path, mode, setting),
                    rrd,
                )
    for path in setting.steer_paths:
        for correction in ("rotate", "steer"):
            for angle in setting.steer_waters:
                vx, vy = _current(setting, angle)
                dotted = {"follow.correction": correction, "fluid.current_x_mps": vx, "fluid.current_y_mps": vy}
                params = config.apply(_follow_params(base, "twin", path, "case 1", setting), dotted=dotted)
                jobs[SteerRun(path, correction, angle)] = (job_follow, params, None)
    for name in presets:
        params = config.load(name)
        jobs[PresetRun(name, "gait")] = (job_gait, params, "analytic")
        jobs[PresetRun(name, "primitives")] = (job_primitives, params, "twin", setting.repetitions)
        for mode in ("case 1", "case 2"):
            jobs[PresetRun(name, mode)] = (job_follow, _follow_params(params, "twin", "straight", mode, setting), None)
    recordings = {key: Path(job[2]) for key, job in jobs.items() if job[0] is job_follow and job[2]}

    def record(key, result) -> None:
        if key in recordings:
            out.record(recordings[key])

    def keep_whole_recordings() -> None:
        """After a stop: each recording its run renamed whole is the run's; one half written is removed."""
        for path in recordings.values():
            Path(str(path) + PARTIAL).unlink(missing_ok=True)
            if path.is_file() and path.relative_to(out.path).as_posix() not in out.manifest.files:
                out.record(path)

    return run_pool(jobs, workers, on_stop=keep_whole_recordings, on_result=record, stop=stop)


# -- tables ---------------------------------------------------------------------------------------------
def write_table(out: outputs.RunFolder, name: str, header: list[str], rows: list[list]) -> str:
    """CSV file and the same table as Markdown (a ``|`` in a cell escaped)."""
    text = io.StringIO(newline="")
    csv.writer(text).writerows([header, *rows])
    out.write_text(f"{name}.csv", text.getvalue())

    def cell(v):
        return (f"{v:.4g}" if isinstance(v, float) else str(v)).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


MATCH_TOLERANCE = 0.25  # "matches": within 25 % of the paper's value (or of its range's ends)
SAME_ORDER_FACTOR = 3.0  # "same order of magnitude": within a factor of 3


def verdict(ours: float, paper: PaperValue | float | tuple) -> str:
    """'matches' within MATCH_TOLERANCE, 'same order of magnitude' within SAME_ORDER_FACTOR, else 'does not
    match'."""
    value = paper.value if isinstance(paper, PaperValue) else paper
    lo, hi = value if isinstance(value, tuple) else (value, value)
    if lo * (1 - MATCH_TOLERANCE) <= ours <= hi * (1 + MATCH_TOLERANCE):
        return "matches"
    if lo / SAME_ORDER_FACTOR <= ours <= hi * SAME_ORDER_FACTOR:
        return "same order of magnitude"
    return "does not match"


def gait_metrics(result: dict) -> dict:
    """Figure 8's numbers of a gait run: per gait and oscillation in its steady cycles, totals (m)."""
    later = steady(result["per_cycle"])
    if later is None:
        raise RuntimeError("a gait run of the study ended before its first whole cycle")
    return {
        "dx_per_gait_m": later["dx_per_cycle_m"],
        "total_dx_m": float(result["pose"][-1, 0] - result["pose"][0, 0]),
        "y_amplitude_m": later["y_peak_to_peak_m"],
        "final_y_drift_m": float(result["pose"][-1, 1] - result["pose"][0, 1]),
    }


def gait_section(results: dict, out: outputs.RunFolder, setting: Setting, base: Params) -> list[str]:
    """Figure 8: the open-loop square gait on both plants and with the paper's ref. [45] hydrodynamics."""
    md: list[str] = []
    g = {model: gait_metrics(results[GaitRun(model)]) for model in ("analytic", "kelasidi", "twin")}
    out.record(figures.xy_against_time({m: results[GaitRun(m)] for m in g}, out.file("figures/fig8a_xy_time.png")))
    trajectories = {m: results[GaitRun(m)]["pose"] for m in g}
    title = "open-loop clockwise square gait"
    out.record(figures.trajectories(trajectories, out.file("figures/fig8b_trajectory.png"), title))
    experiment = {
        "dx_per_gait_m": PAPER["exp_dx_per_gait_m"].value,
        "final_y_drift_m": f"{PAPER['exp_y_drift_m']} (path runs)",
    }
    rows = [
        [
            key,
            g["analytic"][key],
            g["kelasidi"][key],
            g["twin"][key],
            PAPER[f"sim_{key}"].value if f"sim_{key}" in PAPER else "",
            experiment.get(key, ""),
        ]
        for key in ("dx_per_gait_m", "total_dx_m", "y_amplitude_m", "final_y_drift_m")
    ]
    a, k = g["analytic"], g["kelasidi"]
    md += [
        "## Open-loop square gait (Figure 8)",
        "",
        f"Clockwise square, A = {base.gait.amplitude_rad:.3f} rad, T = {base.gait.period_s:g} s, "
        f"{setting.gait_cycles} cycles from rest. `analytic (kelasidi)` is the analytic model with the paper's "
        "ref. [45] hydrodynamics (preset `kelasidi`).",
        "",
        write_table(
            out,
            "table_fig8_gait",
            ["metric", "analytic", "analytic (kelasidi)", "twin", "paper (simulation)", "paper (experiment)"],
            rows,
        ),
        "",
        "![](figures/fig8a_xy_time.png)",
        "![](figures/fig8b_trajectory.png)",
        "",
        f"- Displacement per gait: {a['dx_per_gait_m']:.3f} m (kelasidi {k['dx_per_gait_m']:.3f} m) against the "
        f"paper's {SIM_DX} in simulation: {verdict(a['dx_per_gait_m'], SIM_DX)} "
        f"(kelasidi: {verdict(k['dx_per_gait_m'], SIM_DX)}); against its experiments' {EXP_DX}: "
        f"{verdict(g['twin']['dx_per_gait_m'], EXP_DX)} (twin). The paper's gait amplitude and period and its "
        "coefficients were lost and ours are estimates (A = pi/4, T = 4 s, C_D = 2, C_A = 1); 0.19 m is 57 % "
        "of the swimmer's length per cycle"
        + (
            ", more than either of our hydrodynamic models gives for this gait."
            if max(a["dx_per_gait_m"], k["dx_per_gait_m"]) < SIM_DX.value
            else "."
        )
        + (
            " Our twin is nearer the paper's experiment than its simulation."
            if abs(g["twin"]["dx_per_gait_m"] - EXP_DX.value) < abs(g["twin"]["dx_per_gait_m"] - SIM_DX.value)
            else ""
        ),
        f"- Y oscillation (peak to peak within a cycle): {a['y_amplitude_m']:.3f} m against about {SIM_Y_AMPLITUDE}: "
        f"{verdict(a['y_amplitude_m'], SIM_Y_AMPLITUDE)}; it scales with the gait's amplitude (lost in the paper).",
        f"- Final Y drift: {a['final_y_drift_m']:.3f} m (kelasidi {k['final_y_drift_m']:.3f} m) against {SIM_Y_DRIFT}: "
        f"{verdict(abs(a['final_y_drift_m']), SIM_Y_DRIFT)} "
        f"(kelasidi: {verdict(abs(k['final_y_drift_m']), SIM_Y_DRIFT)})."
        + " All show the sawtooth trajectory and a mean path that leaves the x axis.",
        "",
    ]
    return md


def flow_section(results: dict, out: outputs.RunFolder, setting: Setting, base: Params) -> list[str]:
    """Table 4 and Figure 9: the same gait in a uniform current from every direction."""
    md: list[str] = []
    ref = gait_metrics(results[FlowRun(None)])
    metrics = {angle: gait_metrics(results[FlowRun(angle)]) for angle in current_angles(setting)}
    change_pct = {angle: 100 * (m["total_dx_m"] / ref["total_dx_m"] - 1) for angle, m in metrics.items()}
    label = {angle: "none" if angle is None else f"{angle:.0f} deg" for angle in metrics}
    rows = [
        [label[a], m["total_dx_m"], change_pct[a], m["final_y_drift_m"], m["y_amplitude_m"]] for a, m in metrics.items()
    ]
    trajs = {label[angle]: results[FlowRun(angle)]["pose"] for angle in metrics}
    title = f"square gait in a {setting.current_mps:g} m/s current"
    out.record(figures.trajectories(trajs, out.file("figures/fig9_flow.png"), title))
    changes = [change_pct[a] for a in metrics if a is not None]
    amps = [metrics[a]["y_amplitude_m"] for a in metrics if a is not None]
    md += [
        "## Uniform current (Table 4, Figure 9)",
        "",
        f"Analytic model, the same gait, a current of {setting.current_mps:g} m/s (the paper's speed was lost) "
        "from each direction (the direction the water flows to, from world x):",
        "",
        write_table(
            out,
            "table4_flow",
            ["current", "X displacement (m)", "X change (%)", "Y displacement (m)", "Y oscillation (m)"],
            rows,
        ),
        "",
        "![](figures/fig9_flow.png)",
        "",
        f"- X displacement changes by {min(changes):+.1f} % to {max(changes):+.1f} % "
        f"(paper: reduced by {PAPER['flow_dx_reduction_pct']} in "
        f"every case): "
        + (
            "matches, every case reduces X."
            if max(changes) < 0
            else f"does not match: in {sum(c >= 0 for c in changes)} of {len(changes)} directions the current "
            "carries the swimmer farther."
        ),
        f"- Y oscillation {min(amps):.3f}-{max(amps):.3f} m with the current against {ref['y_amplitude_m']:.3f} m "
        f"without (paper: {SIM_Y_AMPLITUDE} rising up to {PAPER['flow_y_amplitude_max_m']}): "
        + (
            "the current widens it, as in the paper."
            if max(amps) > ref["y_amplitude_m"]
            else "the current does not widen it here."
        ),
        "",
    ]
    return md


def primitives_section(results: dict, out: outputs.RunFolder, setting: Setting, base: Params) -> list[str]:
    """Table 5 and Figure 12: the primitives repeated from rest, their distance, rotation and asymmetry."""
    md: list[str] = []
    rows = []
    for plant in ("twin", "analytic"):
        for sense in ("translate+", "translate-", "rotate+", "rotate-"):
            pose = results[PrimitivesRun(plant)][sense]["pose"]
            d = pose[-1] - pose[0]
            rows.append([plant, sense, float(d[0]), float(d[1]), float(d[2])])
    runs = {("twin", sense): run for sense, run in results[PrimitivesRun("twin")].items()}
    out.record(figures.primitives(runs, out.file("figures/fig12_primitives.png")))
    twin = primitive_metrics(results[PrimitivesRun("twin")], setting.repetitions)
    ratio, rot, per_gait = twin["exp_translation_ratio"], twin["exp_rotation_30_rad"], twin["exp_dx_per_gait_m"]
    rot_ideal = primitive_metrics(results[PrimitivesRun("analytic")], setting.repetitions)["exp_rotation_30_rad"]
    md += [
        "## Primitives (Table 5, Figure 12)",
        "",
        f"Each primitive {setting.repetitions} times from rest (the follower's: A = "
        f"{base.follow.amplitude_rad:g} rad, T = {base.follow.period_s:g} s); net world-frame dx, dy (m) and "
        "dtheta (rad):",
        "",
        write_table(out, "table5_primitives", ["plant", "primitive", "dx (m)", "dy (m)", "dtheta (rad)"], rows),
        "",
        "![](figures/fig12_primitives.png)",
        "",
        f"- Twin, distance per translation primitive: {per_gait:.3f} m against the experiments' {EXP_DX}: "
        f"{verdict(per_gait, EXP_DX)}.",
        f"- Rotation over 30 rotation primitives: {rot:.1f} rad on the twin, {rot_ideal:.1f} rad with ideal joints "
        f"(analytic), against the paper's {PAPER['exp_rotation_30_rad']}. Not a test of the model: "
        f"follow.amplitude_rad = "
        f"{base.follow.amplitude_rad:g} rad was calibrated to give about this rotation (the paper's amplitude was "
        f"lost). Motors against ideal joints: {rot - rot_ideal:+.1f} rad.",
        f"- Negative over positive translation: {ratio:.2f} (the paper saw about {RATIO}): {verdict(ratio, RATIO)}.",
        "",
    ]
    return md


def follow_section(results: dict, out: outputs.RunFolder, setting: Setting, base: Params) -> list[str]:
    """Table 6 and Figures 13-15: path following on every path, both cases and open loop."""
    md: list[str] = []
    rows = []
    for plant in ("twin", "analytic"):
        for path in PATHS:
            for mode in MODES:
                s = results[FollowRun(plant, path, mode)]["summary"]
                rows.append(
                    [
                        plant,
                        path,
                        mode,
                        "yes" if s["reached_end"] else "no",
                        s["mse_m2"],
                        s["max_abs_error_m"],
                        len(s["events"]),
                        s["n_rotation_primitives"],
                    ]
                )
    for path in PATHS:
        runs = {mode: results[FollowRun("twin", path, mode)] for mode in MODES}
        out.record(figures.follow_runs(runs, out.file(f"figures/fig13_{path}.png"), f"{path} path, twin"))
        bands = figures.error_bands(
            {m: r["series"] for m, r in runs.items()},
            {"case 1": 0.10, "case 2": 0.20},
            out.file(f"figures/fig15_{path}.png"),
            f"{path} path, twin",
        )
        out.record(bands)

    def twin(path: str, mode: str) -> dict:
        return results[FollowRun("twin", path, mode)]["summary"]

    lower = all(twin(q, "case 1")["mse_m2"] < twin(q, "case 2")["mse_m2"] for q in PATHS)
    diverges = all(twin(q, "open loop")["mse_m2"] > twin(q, "case 1")["mse_m2"] for q in PATHS)
    more_rot = all(
        twin(q, "case 1")["n_rotation_primitives"] >= twin(q, "case 2")["n_rotation_primitives"] for q in PATHS
    )
    md += [
        "## Path following (Figures 13-15, Table 6)",
        "",
        f"Thresholds case 1 = 0.10 m and case 2 = 0.20 m (estimates), evaluation every {base.follow.eval_every} "
        f"primitives, mocap at {base.mocap.rate_hz:g} Hz with {base.mocap.delay_s:g} s latency:",
        "",
        write_table(
            out,
            "table6_follow",
            ["plant", "path", "mode", "reached end", "MSE (m^2)", "max |e| (m)", "events", "rotations"],
            rows,
        ),
        "",
    ]
    md += [f"![](figures/fig13_{p}.png) ![](figures/fig15_{p}.png)" for p in PATHS]
    md += [
        "",
        "- Open loop diverges (higher MSE than case 1 on every path, twin): "
        + ("yes, as in the paper." if diverges else "no."),
        "- Lower threshold, lower MSE (twin, every path): "
        + ("yes, as in the paper." if lower else "not on every path."),
        "- Lower threshold, at least as many rotations (twin, every path): "
        + ("yes, as in the paper." if more_rot else "no."),
        "",
    ]
    return md


def steer_section(results: dict, out: outputs.RunFolder, setting: Setting, base: Params) -> list[str]:
    """Both corrections, rotate (the paper's) and steer (docs/design.md §7.6), on every path in still water and in
    a current from four directions (twin, case 1)."""
    rows, better = [], []
    for path in setting.steer_paths:
        for angle in setting.steer_waters:
            water = "still" if angle is None else f"toward {angle:g} deg"
            pair = {c: results[SteerRun(path, c, angle)]["summary"] for c in ("rotate", "steer")}
            for correction, s in pair.items():
                rows.append(
                    [
                        path,
                        water,
                        correction,
                        "yes" if s["reached_end"] else "no",
                        "-" if s["time_to_end_s"] is None else s["time_to_end_s"],
                        s["mse_m2"],
                        s["rms_cycle_mean_error_m"],
                        s["max_abs_cycle_mean_error_m"],
                        s["n_rotation_primitives"],
                        s["n_steering_primitives"],
                    ]
                )
            better.append(pair["steer"]["mse_m2"] < pair["rotate"]["mse_m2"])
    steer = [results[SteerRun(p, "steer", a)]["summary"] for p in setting.steer_paths for a in setting.steer_waters]
    header = [
        "path",
        "water",
        "correction",
        "reached end",
        "time (s)",
        "MSE (m^2)",
        "cycle-mean RMS after alignment (m)",
        "cycle-mean max |e| after alignment (m)",
        "rotations",
        "steering cycles",
    ]
    return [
        "## Steering while swimming",
        "",
        f"Case 1 on the twin with the paper's correction (rotate) and with steering every cycle (steer), in still "
        f"water and in a {setting.current_mps:g} m/s current toward {len(setting.steer_waters) - 1} directions:",
        "",
        write_table(out, "table_steer", header, rows),
        "",
        f"- Steering reaches the end in {sum(s['reached_end'] for s in steer)} of {len(steer)} runs, and has the "
        f"lower MSE in {sum(better)} of {len(better)} path and water pairs.",
        "",
    ]


def primitive_metrics(runs: dict, repetitions: int) -> dict:
    """Distance per translation primitive, negative over positive translation, rotation over 30 rotations."""
    d = {sense: run["pose"][-1] - run["pose"][0] for sense, run in runs.items()}
    forward, backward = np.hypot(*d["translate+"][:2]), np.hypot(*d["translate-"][:2])
    return {
        "exp_dx_per_gait_m": (forward + backward) / 2 / repetitions,
        "exp_translation_ratio": backward / max(forward, 1e-12),
        "exp_rotation_30_rad": (abs(d["rotate+"][2]) + abs(d["rotate-"][2])) / 2 * 30 / repetitions,
    }


def presets_section(results: dict, out: outputs.RunFolder, setting: Setting, base: Params) -> list[str]:
    """The paper's numbers against each preset given with --presets, side by side."""
    names = list(dict.fromkeys(key.preset for key in results if isinstance(key, PresetRun)))
    if not names:
        return []
    values: dict[str, dict] = {}
    for name in names:
        g = gait_metrics(results[PresetRun(name, "gait")])
        values[name] = {
            "sim_dx_per_gait_m": abs(g["dx_per_gait_m"]),
            "sim_y_amplitude_m": g["y_amplitude_m"],
            "sim_final_y_drift_m": abs(g["final_y_drift_m"]),
            **primitive_metrics(results[PresetRun(name, "primitives")], setting.repetitions),
            "exp_straight_rotations_case_1": results[PresetRun(name, "case 1")]["summary"]["n_rotation_primitives"],
            "exp_straight_rotations_case_2": results[PresetRun(name, "case 2")]["summary"]["n_rotation_primitives"],
        }
    rows = [
        [
            PAPER[key].where,
            str(PAPER[key]),
            *(f"{values[n][key]:.3g} ({verdict(values[n][key], PAPER[key])})" for n in names),
        ]
        for key in values[names[0]]
    ]
    matches = {n: sum(verdict(values[n][k], PAPER[k]) == "matches" for k in values[n]) for n in names}
    return [
        "## The presets side by side",
        "",
        "Each preset as it stands: its own gait on the analytic model (the simulated figures), the follower's "
        f"primitives {setting.repetitions} times from rest on the twin, and the straight path at both cases "
        "on the twin.",
        "",
        write_table(out, "table_presets", ["the paper's", "value", *names], rows),
        "",
        *(f"- `{n}` matches {matches[n]} of the {len(rows)} numbers." for n in names),
        "",
    ]


def report(results: dict, out: outputs.RunFolder, setting: Setting, base: Params, stop: StopToken) -> Path:
    """report.md (written whole), the CSV tables and the figures, one section function after another: the
    same results give the same bytes (the run's timing is in timings.json)."""
    md = [
        "# The paper's results, reproduced on the twin and the analytic model",
        "",
        "Generated by `purcell-twin reproduce` with the parameters in `params.toml`"
        f"{' (reduced setting: --quick)' if setting != Setting() else ''}. The analytic model stands for the "
        "paper's simulations, the MuJoCo twin (motors, PD, 10 Hz motion capture) for its experiments. "
        "Figures are in `figures/`, tables in `*.csv`, recordings of the twin's path-following runs in "
        "`recordings/` (open with `rerun FILE.rrd`).",
        "",
    ]
    for section in (gait_section, flow_section, primitives_section, follow_section, steer_section, presets_section):
        stop.check()  # a stop while the report is made: the figures and tables so far stay, no report
        md += section(results, out, setting, base)
    return out.write_text("report.md", "\n".join(md) + "\n")


def reproduce(
    base: Params,
    out: outputs.RunFolder,
    setting: Setting = Setting(),
    workers: int | None = None,
    presets: tuple[str, ...] = (),
    stop: StopToken | None = None,
) -> Path:
    """Run the study and write its report; the wall time and the cores it ran on go to timings.json."""
    start = time.perf_counter()
    results = run_study(base, out, setting, workers, presets, stop)
    path = report(results, out, setting, base, stop or StopToken())
    out.write_json("timings.json", {"wall_time_s": time.perf_counter() - start, "cores": os.cpu_count()})
    return path
