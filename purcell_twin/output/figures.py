"""PNG figures of runs (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)

from purcell_twin.output.outputs import write_whole  # noqa: E402
from twin.trajectory import CycleRow  # noqa: E402


def _save(fig, path: Path) -> Path:
    """The figure as a PNG at ``path``, written whole and never over a file already there."""
    fig.tight_layout()
    try:  # "tight" keeps the legends beside the axes in the image
        return write_whole(path, lambda fh: fig.savefig(fh, format="png", dpi=120, bbox_inches="tight"), False)
    finally:
        plt.close(fig)


def _legend(ax, **kwargs) -> None:
    """The legend beside the axes, right of them, never over the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8, **kwargs)


def motor_responses(series: dict, kind: str, path: Path) -> Path:
    """Reference and achieved angle of each joint for the ``step`` or ``ramp`` test (paper Figure 7)."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for joint, colour in (("rear", "tab:blue"), ("front", "tab:orange")):
        s = series[f"{kind}_{joint}"]
        axes[0].plot(s["t"], s["angle"], color=colour, label=f"{joint} joint")
        axes[0].plot(s["t"], s["reference"], color=colour, linestyle="--", linewidth=0.8)
        axes[1].plot(s["t"], s["voltage"], color=colour, label=f"{joint} motor")
    axes[0].set_ylabel("angle (rad); dashed: reference")
    axes[1].set_ylabel("voltage (V)")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(f"{kind} response on the twin")
    for ax in axes:
        _legend(ax)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def trajectory(series: dict, path: Path, title: str) -> Path:
    """The central link's trajectory, with the target path, the received mocap samples and the events."""
    fig, ax = plt.subplots(figsize=(7, 5.5))
    if "path_points" in series:
        pts = series["path_points"]
        ax.plot(pts[:, 0], pts[:, 1], color="tab:green", linewidth=2, label="path")
    if series.get("mocap_t") is not None and len(series.get("mocap_t", [])):
        got = series["mocap_pose"][series["mocap_arrived"]]
        ax.plot(got[:, 0], got[:, 1], ".", color="0.6", markersize=2, label="mocap samples received")
    ax.plot(series["pose"][:, 0], series["pose"][:, 1], color="tab:orange", linewidth=1, label="central link")
    _events(ax, series)
    _planar(ax, title)
    return _save(fig, path)


def _events(ax, series: dict, colour="tab:purple") -> None:
    """Event markers: squares for segment events, circles for deviations, triangles for anticipated ones."""
    if not len(series.get("event_t", [])):
        return
    xy = series["event_xy"]
    for kind, marker in (("segment", "s"), ("deviation", "o"), ("anticipated", "^")):
        sel = series["event_kind"] == kind
        if sel.any():
            ax.plot(xy[sel, 0], xy[sel, 1], marker, color=colour, fillstyle="none", markersize=9, label=f"{kind} event")


def error_bands(runs: dict[str, dict], thresholds: dict[str, float], path: Path, title: str) -> Path:
    """e against normalised time t / t_f for each run (true, true cycle mean, and the follower's estimate at
    each primitive end), with each threshold's band (paper Figure 15)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for (label, series), colour in zip(runs.items(), plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        t = series["t"]
        ax.plot(t / t[-1], series["error_m"], color=colour, linewidth=0.6, alpha=0.6, label=f"e, {label}")
        if "error_cycle_mean_m" in series:
            mean = series["error_cycle_mean_m"]
            ax.plot(t / t[-1], mean, color=colour, linewidth=1.6, label=f"e cycle mean, {label}")
        if len(series.get("estimate_t", [])):
            ax.plot(
                series["estimate_t"] / t[-1],
                series["estimate_error_m"],
                ".",
                color=colour,
                markersize=4,
                label=f"e estimated by the follower, {label}",
            )
        if label in thresholds:
            th = thresholds[label]
            ax.axhline(th, color=colour, linewidth=0.8, linestyle="--")
            ax.axhline(-th, color=colour, linewidth=0.8, linestyle="--")
    ax.set_xlabel("normalised time t / t_f (-)")
    ax.set_ylabel("cross-track error e (m); dashed: +-e_th")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    _legend(ax)
    return _save(fig, path)


def error_band(series: dict, threshold_m: float | None, path: Path, title: str) -> Path:
    """e against t / t_f of one run with its threshold band."""
    return error_bands({"true": series}, {} if threshold_m is None else {"true": threshold_m}, path, title)


JOINT_WINDOW_CYCLES = 3


def joints(series: dict, path: Path, period_s: float) -> Path:
    """Reference and true joint angles against time over the last few cycles of the run (a long run's
    whole record would be a solid band)."""
    t = series["t"]
    shown = t >= t[-1] - JOINT_WINDOW_CYCLES * period_s - 1e-9
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for j, (joint, colour) in enumerate((("rear", "tab:blue"), ("front", "tab:orange"))):
        ax.plot(t[shown], series["alpha"][shown, j], color=colour, linewidth=1, label=f"{joint} (true)")
        ax.plot(
            t[shown],
            series["alpha_ref"][shown, j],
            color=colour,
            linewidth=0.7,
            linestyle="--",
            label=f"{joint} reference",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint angle (rad)")
    ax.set_title(
        f"joints, the last {JOINT_WINDOW_CYCLES} periods of {period_s:g} s" if shown.sum() < len(t) else "joints"
    )
    ax.grid(alpha=0.3)
    _legend(ax)
    return _save(fig, path)


def comparison(
    twin, analytic, twin_cycles: list[CycleRow], analytic_cycles: list[CycleRow], path: Path, title: str
) -> Path:
    """Both central-link trajectories overlaid, and the per-cycle displacement and rotation as bars."""
    fig, (ax, bars, turns) = plt.subplots(1, 3, figsize=(13, 4), gridspec_kw={"width_ratios": [2, 1, 1]})
    ax.plot(twin.pose[:, 0], twin.pose[:, 1], color="tab:orange", label="twin")
    ax.plot(analytic.pose[:, 0], analytic.pose[:, 1], color="tab:blue", linestyle="--", label="analytic")
    _planar(ax, title)
    k = range(1, len(twin_cycles) + 1)
    per_cycle = {
        "dx per cycle (mm)": ([c["dx_m"] for c in twin_cycles], [c["dx_m"] for c in analytic_cycles]),
        "dtheta per cycle (mrad)": ([c["dtheta_rad"] for c in twin_cycles], [c["dtheta_rad"] for c in analytic_cycles]),
    }
    for axis, (label, (of_twin, of_analytic)) in zip((bars, turns), per_cycle.items()):
        axis.bar([i - 0.2 for i in k], [1000 * v for v in of_twin], width=0.4, color="tab:orange", label="twin")
        axis.bar(
            [i + 0.2 for i in k],
            [1000 * v for v in of_analytic],
            width=0.4,
            color="tab:blue",
            label="analytic",
        )
        axis.set_xlabel("cycle")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3, axis="y")
    _legend(turns)
    return _save(fig, path)


def _planar(ax, title: str) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    _legend(ax)


def trajectories(poses: dict, path: Path, title: str) -> Path:
    """Several central-link trajectories, label -> (n, 3) poses (paper Figures 8b and 9)."""
    fig, ax = plt.subplots(figsize=(7, 5))
    for label, pose in poses.items():
        ax.plot(pose[:, 0], pose[:, 1], linewidth=1, label=label)
    _planar(ax, title)
    return _save(fig, path)


def xy_against_time(runs: dict[str, dict], path: Path) -> Path:
    """X and Y of the central link against time for each run (paper Figure 8a)."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for label, run in runs.items():
        axes[0].plot(run["t"], run["pose"][:, 0], label=label)
        axes[1].plot(run["t"], run["pose"][:, 1], label=label)
    axes[0].set_ylabel("X (m)")
    axes[1].set_ylabel("Y (m)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    _legend(axes[0])
    return _save(fig, path)


def primitives(runs: dict[tuple, dict], path: Path) -> Path:
    """Displacement (m) and rotation (rad) of the central link against time for each primitive, on axes of
    their own (paper Figure 12)."""
    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.2 * len(runs)), sharex=True, squeeze=False)
    for (move, turn), ((plant, sense), run) in zip(axes, runs.items()):
        pose = run["pose"] - run["pose"][0]
        move.plot(run["t"], pose[:, 0], label="x")
        move.plot(run["t"], pose[:, 1], label="y")
        turn.plot(run["t"], pose[:, 2], color="tab:green", label="theta")
        move.set_ylabel("displacement (m)")
        turn.set_ylabel("rotation (rad)")
        move.set_title(f"{sense} ({plant})", fontsize=9)
        for ax in (move, turn):
            ax.grid(alpha=0.3)
    _legend(axes[0, 1], handles=[*axes[0, 0].get_lines(), *axes[0, 1].get_lines()])
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    return _save(fig, path)


def follow_runs(runs: dict[str, dict], path: Path, title: str) -> Path:
    """Trajectories of path-following runs over their path with their events, one panel per run; the
    closed-loop panels share their axes (paper Figure 13)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 5), squeeze=False)
    closed = [ax for ax, label in zip(axes[0], runs) if label != "open loop"]
    for ax in closed[1:]:
        ax.sharex(closed[0])
        ax.sharey(closed[0])
    for ax, ((label, run), colour) in zip(axes[0], zip(runs.items(), ("tab:orange", "tab:blue", "tab:red"))):
        s = run["series"]
        ax.plot(s["path_points"][:, 0], s["path_points"][:, 1], color="tab:green", linewidth=2, label="path")
        ax.plot(s["pose"][:, 0], s["pose"][:, 1], color=colour, linewidth=0.8, label="central link")
        _events(ax, s, "tab:purple")
        ax.set_aspect("equal", adjustable="box" if ax in closed else "datalim")  # shared axes keep one box
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{title}: {label}", fontsize=9)
        ax.grid(alpha=0.3)
    _legend(axes[0, -1])
    return _save(fig, path)


def calibration_residuals(rows: list[dict], path: Path) -> Path:
    """Every measured metric's residual in units of its uncertainty, before and after a fit; held-out
    experiments' predictions hatched. Residuals beyond +-10 are drawn at the edge."""
    labels, before, after, held = [], [], [], []
    for row in rows:
        for t in row["targets"]:
            labels.append(f"{row['name']}: {t['metric']}")
            before.append(t["residual_before"])
            after.append(t["residual_after"])
            held.append(row["held_out"])
    fig, ax = plt.subplots(figsize=(8, 0.35 * len(labels) + 1.5))
    y = range(len(labels))
    clip = 10.0

    def shown(values):
        return [float("nan") if v is None else max(-clip, min(clip, v)) for v in values]

    ax.barh([k + 0.2 for k in y], shown(before), height=0.4, color="tab:gray", label="start")
    bars = ax.barh([k - 0.2 for k in y], shown(after), height=0.4, color="tab:blue", label="fitted")
    for bar, is_held in zip(bars, held):
        if is_held:
            bar.set_hatch("//")
            bar.set_color("tab:orange")
    ax.axvspan(-1, 1, color="tab:green", alpha=0.15, label="within 1 sigma")
    ax.set_yticks(list(y), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(-clip * 1.05, clip * 1.05)
    ax.set_xlabel("(model - measured) / sigma; orange hatched: held out, predicted")
    ax.grid(alpha=0.3, axis="x")
    _legend(ax)
    return _save(fig, path)


def shape_loops(loops: dict[str, np.ndarray], bound_rad: float, path: Path) -> Path:
    """Gaits' loops in shape space, label -> (n, 2) joint angles (rad), inside the amplitude bound's square."""
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for label, alpha in loops.items():
        closed = np.vstack([alpha, alpha[:1]])
        ax.plot(closed[:, 0], closed[:, 1], linewidth=1.5, label=label)
        ax.plot(*alpha[0], "o", color=ax.lines[-1].get_color(), markersize=4)
    b = bound_rad
    ax.plot([-b, b, b, -b, -b], [-b, -b, b, b, -b], color="grey", linewidth=0.8, linestyle=":", label="bound")
    ax.set_aspect("equal")
    ax.set_xlabel("alpha1, rear joint (rad)")
    ax.set_ylabel("alpha2, front joint (rad)")
    ax.set_title("gaits in shape space (dot: start)")
    ax.grid(alpha=0.3)
    _legend(ax)
    return _save(fig, path)


def optimisation_history(history: list[dict], label: str, path: Path) -> Path:
    """Each search's penalised objective per evaluation (the gaits within the limits) and its best so far;
    ``label`` names what is plotted (the objective, negated where it is maximised)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for search in dict.fromkeys(e["search"] for e in history):
        values = np.array([e["penalised"] for e in history if e["search"] == search])
        feasible = np.array([e["feasible"] for e in history if e["search"] == search], dtype=bool)
        k = np.arange(1, len(values) + 1)
        line = ax.plot(k[feasible], values[feasible], ".", markersize=2, alpha=0.5, label=f"{search}: evaluations")
        best = np.minimum.accumulate(np.where(feasible, values, np.inf))
        shown = np.isfinite(best)
        ax.plot(k[shown], best[shown], color=line[0].get_color(), linewidth=1.5, label=f"{search}: best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    _legend(ax)
    return _save(fig, path)


def points(series: dict[str, list[tuple[float, float]]], xlabel: str, ylabel: str, path: Path) -> Path:
    """Label -> (x, y) points, each series joined in the order of x."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for label, pts in series.items():
        if pts:
            xy = np.array(sorted(pts))
            ax.plot(xy[:, 0], xy[:, 1], "o-", markersize=4, linewidth=1, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    _legend(ax)
    return _save(fig, path)
