"""The README's path-following tables and their verdicts, computed from runs: every path with case 1, case 2
and open loop on both plants; then the twin in case 1 under a 1 cm/s current from four directions and
under a late, lossy motion capture; then rotate against steer on the twin, every path and both cases, in still
water and in a 1 cm/s current from eight directions, with the steering targets checked, also over four seeds.
``--write README.md`` replaces the block between the markers."""

from __future__ import annotations

import argparse
import math
from multiprocessing import Pool

from readme_block import add_write_option, publish

from purcell_twin.runs.follow_run import run_follow
from purcell_twin.settings import config

PATHS = ("straight", "inclined", "combined")
PLANTS = ("twin", "analytic")
MODES = {
    "case 1 (0.10 m)": {"follow.threshold_m": 0.10},
    "case 2 (0.20 m)": {"follow.threshold_m": 0.20},
    "open loop": {"follow.open_loop": True},
}
CURRENTS = {f"current toward {deg} deg": math.radians(deg) for deg in (0, 90, 180, 270)}
MOCAP = {
    "mocap 2 s late, 30 % lost": {"mocap.delay_s": 2.0, "mocap.loss": 0.3},
    "mocap 3 s late, 30 % lost": {"mocap.delay_s": 3.0, "mocap.loss": 0.3},
}
HEADER = (
    "| plant | path | run | reached the end (s) | MSE (cm²) | cycle-mean MSE (cm²) | max abs(e) (cm) "
    "| cycle-mean max abs(e) (cm) | in the band | segment / deviation / anticipated events | rotations |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)


def current(angle_rad: float | None) -> dict[str, float]:
    """The dotted overrides of a 1 cm/s current toward ``angle_rad`` from world x; still water for None."""
    if angle_rad is None:
        return {"fluid.current_x_mps": 0.0, "fluid.current_y_mps": 0.0}
    return {"fluid.current_x_mps": 0.01 * math.cos(angle_rad), "fluid.current_y_mps": 0.01 * math.sin(angle_rad)}


def run(job: tuple[str, str, str, dict]) -> tuple[str, str, str, dict]:
    plant, path, label, dotted = job
    summary, _ = run_follow(config.load(dotted={"follow.plant": plant, "follow.path": path, **dotted}))
    return plant, path, label, summary


def row(plant: str, path: str, label: str, s: dict) -> str:
    events = " / ".join(str(s["events_by_kind"][k]) for k in ("segment", "deviation", "anticipated"))
    end = f"yes ({s['time_to_end_s']:.0f})" if s["reached_end"] else f"no ({s['status']})"
    return (
        f"| {plant} | {path} | {label} | {end} | {s['mse_m2'] * 1e4:.1f} | {s['mse_cycle_mean_m2'] * 1e4:.1f} "
        f"| {s['max_abs_error_m'] * 100:.1f} | {s['max_abs_cycle_mean_error_m'] * 100:.1f} "
        f"| {s['in_band_fraction'] * 100:.0f} % | {events} | {s['n_rotation_primitives']} |"
    )


def verdicts(results: dict) -> list[str]:
    """What the tables show, counted from them."""
    pairs = [(plant, path) for plant in PLANTS for path in PATHS]
    one = {k: results[(*k, "case 1 (0.10 m)")] for k in pairs}
    two = {k: results[(*k, "case 2 (0.20 m)")] for k in pairs}
    opened = {k: results[(*k, "open loop")] for k in pairs}
    lower_mse = sum(one[k]["mse_m2"] < two[k]["mse_m2"] for k in pairs)
    same = [f"{plant} {path}" for plant, path in pairs if one[(plant, path)]["mse_m2"] == two[(plant, path)]["mse_m2"]]
    more_rotations = [k for k in pairs if one[k]["n_rotation_primitives"] >= two[k]["n_rotation_primitives"]]
    fewer = ", ".join(f"{plant} {path}" for plant, path in pairs if (plant, path) not in more_rotations)

    def beats_open(case: dict) -> str:
        lost = [
            f"{plant} {path}"
            for plant, path in pairs
            if case[(plant, path)]["mse_m2"] >= opened[(plant, path)]["mse_m2"]
        ]
        return f"{len(pairs) - len(lost)} of {len(pairs)}" + (f" (not: {', '.join(lost)})" if lost else "")

    worst = max(
        s["max_abs_cycle_mean_error_m"] / s["threshold_m"] for key, s in results.items() if key[2].startswith("case")
    )
    return [
        f"- The lower threshold gives the lower MSE in {lower_mse} of {len(pairs)} plant and path pairs"
        + (f" (the same run, no threshold reached: {', '.join(same)})" if same else "")
        + f", and at least as many rotation primitives in {len(more_rotations)}"
        + (f" (not: {fewer})." if fewer else "."),
        f"- Closed loop beats open loop in MSE in {beats_open(one)} pairs in case 1, {beats_open(two)} in case 2.",
        f"- In still water the cycle-mean |e| peaks at {worst:.2f} e_th over both cases, plants and paths.",
    ]


def disturbance_verdicts(results: dict, still: dict) -> list[str]:
    """What the disturbance table shows; ``still`` holds the undisturbed case 1 runs by path."""
    current = [s for key, s in results.items() if key[2] in CURRENTS]
    late = {key: s for key, s in results.items() if key[2] in MOCAP}
    in_band = [s["in_band_fraction"] * 100 for s in current]
    extra = [s["n_rotation_primitives"] - still[key[1]]["n_rotation_primitives"] for key, s in late.items()]
    return [
        f"- With the current the twin reaches the end in {sum(s['reached_end'] for s in current)} of "
        f"{len(current)} runs; the cycle-mean |e| peaks at "
        f"{max(s['max_abs_cycle_mean_error_m'] / s['threshold_m'] for s in current):.2f} e_th, and the cycle mean "
        f"is inside the band {min(in_band):.0f}-{max(in_band):.0f} % of the time.",
        f"- With the late, lossy motion capture it reaches the end in {sum(s['reached_end'] for s in late.values())} "
        f"of {len(late)} runs, with {min(extra):+d} to {max(extra):+d} rotation primitives against the prompt one.",
    ]


CORRECTIONS = ("rotate", "steer")
EIGHT = {f"{deg} deg": math.radians(deg) for deg in range(0, 360, 45)}
STEER_HEADER = (
    "| path | case | water | correction | reached the end (s) | cycle-mean RMS after 10 s (cm) "
    "| cycle-mean max abs(e) after 10 s (cm) | MSE (cm²) | rotation / steering primitives |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


LATE = "still, mocap 2 s late, 30 % lost"
STEER_PERIOD_S = config.load().follow.steer_period_s  # rotate is also run at it, to compare at one period


def steer_jobs() -> list[tuple[str, str, str, dict]]:
    """Both corrections on every path and case, in still water and in the eight currents, and in case 1 with the
    late, lossy motion capture (the label carries all)."""
    waters = {"still": None, **{f"1 cm/s toward {k}": a for k, a in EIGHT.items()}}
    jobs = []
    for path in PATHS:
        for case, threshold in (("case 1", 0.10), ("case 2", 0.20)):
            for water, angle in waters.items():
                for correction in CORRECTIONS:
                    dotted = {"follow.threshold_m": threshold, "follow.correction": correction, **current(angle)}
                    jobs.append(("twin", path, f"{case}|{water}|{correction}", dotted))
        for correction in CORRECTIONS:
            dotted = {"follow.correction": correction, **MOCAP["mocap 2 s late, 30 % lost"]}
            jobs.append(("twin", path, f"case 1|{LATE}|{correction}", dotted))
    return jobs


def steer_row(path: str, label: str, s: dict) -> str:
    case, water, correction = label.split("|")
    end = f"yes ({s['time_to_end_s']:.0f})" if s["reached_end"] else f"no ({s['status']})"
    return (
        f"| {path} | {case} | {water} | {correction} | {end} | {s['rms_cycle_mean_error_m'] * 100:.1f} "
        f"| {s['max_abs_cycle_mean_error_m'] * 100:.1f} | {s['mse_m2'] * 1e4:.1f} "
        f"| {s['n_rotation_primitives']} / {s['n_steering_primitives']} |"
    )


def span(runs: list[dict], key: str, scale: float, spec: str) -> str:
    """The range of a figure over runs, as "low-high" in the given format."""
    values = [s[key] * scale for s in runs]
    return f"{min(values):{spec}}-{max(values):{spec}}"


def steer_verdicts(runs: dict) -> list[str]:
    """The steering targets, counted from the runs: in the currents (RMS, largest error, time against still water)
    and in still water (RMS, MSE and time against rotate on the same run)."""
    steer = {key: s for key, s in runs.items() if key[1].endswith("|steer")}
    still = {(path, label.split("|")[0]): s for (path, label), s in steer.items() if "|still|" in label}
    rotate_still = {
        (path, label.split("|")[0]): s for (path, label), s in runs.items() if label.endswith("|still|rotate")
    }
    current = {key: s for key, s in steer.items() if "|1 cm/s" in key[1]}
    late = [s for key, s in steer.items() if f"|{LATE}|" in key[1]]
    rms = [s["rms_cycle_mean_error_m"] for s in current.values()]
    worst = [s["max_abs_cycle_mean_error_m"] for s in current.values()]
    slow = [
        key
        for key, s in current.items()
        if not s["reached_end"] or s["time_to_end_s"] > 1.5 * still[(key[0], key[1].split("|")[0])]["time_to_end_s"]
    ]
    pairs = list(still)
    rotating = [s for (_, label), s in runs.items() if label.endswith("|rotate") and "|1 cm/s" in label]
    rotating_rms = [s["rms_cycle_mean_error_m"] for s in rotating]
    rotating_worst = [s["max_abs_cycle_mean_error_m"] for s in rotating]
    return [
        f"- Steering in a 1 cm/s current ({len(current)} runs): cycle-mean RMS after the first 10 s "
        f"{min(rms) * 100:.1f}-{max(rms) * 100:.1f} cm, at most 3 cm in {sum(r <= 0.03 for r in rms)}; largest "
        f"{max(worst) * 100:.1f} cm, at most 10 cm in {sum(w <= 0.10 for w in worst)}; the end reached within 1.5x "
        f"the still-water time in {len(current) - len(slow)}.",
        f"- Steering in still water ({len(pairs)} runs): cycle-mean RMS at most 2 cm in "
        f"{sum(still[k]['rms_cycle_mean_error_m'] <= 0.02 for k in pairs)}; MSE at most 0.7x rotate's in "
        f"{sum(still[k]['mse_m2'] <= 0.7 * rotate_still[k]['mse_m2'] for k in pairs)} and at most rotate's in "
        f"{sum(still[k]['mse_m2'] <= rotate_still[k]['mse_m2'] for k in pairs)}; no slower than rotate in "
        f"{sum(still[k]['time_to_end_s'] <= rotate_still[k]['time_to_end_s'] for k in pairs)}.",
        f"- Rotating in the same currents: cycle-mean RMS {min(rotating_rms) * 100:.1f}-{max(rotating_rms) * 100:.1f} "
        f"cm, largest {max(rotating_worst) * 100:.1f} cm.",
        f"- Steering with the motion capture 2 s late and 30 % lost ({len(late)} runs, still water): the end reached "
        f"in {sum(s['reached_end'] for s in late)}, in {span(late, 'sim_time_s', 1, '.0f')} s; cycle-mean RMS after "
        f"the first 10 s {span(late, 'rms_cycle_mean_error_m', 100, '.1f')} cm; "
        f"{span(late, 'n_rotation_primitives', 1, 'd')} rotations on the spot.",
    ]


SEEDS = (0, 1, 2, 3)


def seed_jobs() -> list[tuple[str, str, str, dict]]:
    """On every motion-capture seed of SEEDS: steering on every path in still water and in the eight currents,
    and rotating in still water in both cases, as it is and at steering's period (case 1 for steering: the
    threshold changes only its logged events)."""
    jobs = []
    for seed in SEEDS:
        for path in PATHS:
            for water, angle in {"still": None, **EIGHT}.items():
                dotted = {"follow.correction": "steer", **current(angle), "mocap.seed": seed}
                jobs.append(("twin", path, f"seed {seed}|case 1|{water}|steer", dotted))
            for case, threshold in (("case 1", 0.10), ("case 2", 0.20)):
                dotted = {"follow.threshold_m": threshold, "mocap.seed": seed}
                jobs.append(("twin", path, f"seed {seed}|{case}|still|rotate", dotted))
                alike = {**dotted, "follow.period_s": STEER_PERIOD_S}
                jobs.append(("twin", path, f"seed {seed}|{case}|still|rotate at steering's period", alike))
    return jobs


def seed_verdicts(runs: dict) -> list[str]:
    """The steering targets counted over SEEDS, from :func:`seed_jobs`' runs keyed by (path, label)."""
    steer = {key: s for key, s in runs.items() if key[1].endswith("|steer")}
    still = {(path, label.split("|")[0]): s for (path, label), s in steer.items() if "|still|" in label}
    rotate = {(path, *label.split("|")[:2]): s for (path, label), s in runs.items() if label.endswith("|rotate")}
    alike = {
        (path, *label.split("|")[:2]): s for (path, label), s in runs.items() if label.endswith("steering's period")
    }
    current = {key: s for key, s in steer.items() if "|still|" not in key[1]}
    compared = [(still[(path, seed)], r) for (path, seed, _), r in rotate.items()]
    compared_alike = [(still[(path, seed)], r) for (path, seed, _), r in alike.items()]
    in_time = [
        s["reached_end"] and s["time_to_end_s"] <= 1.5 * still[(path, label.split("|")[0])]["time_to_end_s"]
        for (path, label), s in current.items()
    ]
    return [
        f"- Over the motion capture's seeds {SEEDS[0]}-{SEEDS[-1]}, steering in still water ({len(still)} runs): "
        f"cycle-mean RMS at most 2 cm in {sum(s['rms_cycle_mean_error_m'] <= 0.02 for s in still.values())}; "
        f"against rotate on the same seed and path ({len(compared)} pairs, both cases), MSE at most 0.7x rotate's "
        f"in {sum(s['mse_m2'] <= 0.7 * r['mse_m2'] for s, r in compared)} and no slower in "
        f"{sum(s['time_to_end_s'] <= r['time_to_end_s'] + 1e-6 for s, r in compared)}; against rotate run at "
        f"steering's period (follow.period_s = follow.steer_period_s, {STEER_PERIOD_S:g} s), "
        f"MSE at most 0.7x in {sum(s['mse_m2'] <= 0.7 * r['mse_m2'] for s, r in compared_alike)} and no slower in "
        f"{sum(s['time_to_end_s'] <= r['time_to_end_s'] + 1e-6 for s, r in compared_alike)} of "
        f"{len(compared_alike)}.",
        f"- Over the same seeds in the eight currents ({len(current)} runs): cycle-mean RMS at most 3 cm in "
        f"{sum(s['rms_cycle_mean_error_m'] <= 0.03 for s in current.values())}, largest at most 10 cm in "
        f"{sum(s['max_abs_cycle_mean_error_m'] <= 0.10 for s in current.values())}, the end within 1.5x the "
        f"still-water time in {sum(in_time)}; RMS {span(list(current.values()), 'rms_cycle_mean_error_m', 100, '.1f')} "
        f"cm, largest {max(s['max_abs_cycle_mean_error_m'] for s in current.values()) * 100:.1f} cm.",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_write_option(parser)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    base = [(plant, path, label, dotted) for plant in PLANTS for path in PATHS for label, dotted in MODES.items()]
    disturbed = [("twin", path, label, current(a)) for path in PATHS for label, a in CURRENTS.items()] + [
        ("twin", path, label, dotted) for path in PATHS for label, dotted in MOCAP.items()
    ]
    steering, seeded = steer_jobs(), seed_jobs()
    with Pool(args.workers) as pool:
        done = {(p, path, label): s for p, path, label, s in pool.map(run, base + disturbed + steering + seeded)}
    results = {key: done[key[:3]] for key in (job[:3] for job in base)}
    disturbances = {key: done[key[:3]] for key in (job[:3] for job in disturbed)}
    still = {path: done[("twin", path, "case 1 (0.10 m)")] for path in PATHS}
    lines = [HEADER, *(row(*key, s) for key, s in results.items()), "", *verdicts(results), ""]
    lines += [HEADER, *(row(*key, s) for key, s in disturbances.items()), ""]
    lines += disturbance_verdicts(disturbances, still)
    steered = {(path, label): done[("twin", path, label)] for _, path, label, _ in steering}
    lines += ["", STEER_HEADER, *(steer_row(path, label, s) for (path, label), s in steered.items()), ""]
    lines += steer_verdicts(steered)
    lines += seed_verdicts({(path, label): done[("twin", path, label)] for _, path, label, _ in seeded})
    block = "\n".join(lines)
    publish(block, args.write, "follow-tables")


if __name__ == "__main__":
    main()
