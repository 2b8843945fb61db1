"""Throughput benchmark: each plant against a baseline measured in the same run; prints a Markdown table."""

from __future__ import annotations

import argparse
import time

from controllers.gaits import gait_from_params
from twin import config
from twin.analytic import AnalyticModel


def best_of(fn, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls, s (the least disturbed by the shared machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def analytic_rows(repeats: int) -> list[tuple[str, float, float]]:
    """(name, simulated s, wall s) of the analytic model, 10 cycles of the default 4 s square gait."""
    params = config.load(dotted={"gait.cycles": 10})
    gait = gait_from_params(params)
    rows = []
    for regime in ("inertial", "stokes"):
        model = AnalyticModel(config.apply(params, dotted={"sim.regime": regime}))
        model.simulate(gait, 1)  # compile and warm up
        wall = best_of(lambda model=model: model.simulate(gait, 10), repeats)
        rows.append((f"analytic {regime}, 10 x 4 s square", 10 * gait.period_s, wall))
    return rows


def twin_rows(repeats: int) -> list[tuple[str, float, float]]:
    """(name, simulated s, wall s) of the twin (1 ms step, PD at 200 Hz) and of a bare mj_step loop."""
    import mujoco

    from twin.twin_plant import TwinPlant

    params = config.load()
    gait = gait_from_params(params)
    duration = 2 * gait.period_s
    rows = []
    bare = TwinPlant(config.apply(params, dotted={"hydro.model": "native"}))
    n_steps = round(duration / bare.model.opt.timestep)

    def bare_loop():
        for _ in range(n_steps):
            mujoco.mj_step(bare.model, bare.data)

    rows.append(("bare mj_step loop (native model)", duration, best_of(bare_loop, repeats)))
    for model in ("native", "native_complete", "morison"):
        plant = TwinPlant(config.apply(params, dotted={"hydro.model": model}))
        plant.run_gait(gait, 1)  # compile and warm up
        rows.append(
            (f"twin {model} + Python PD", duration, best_of(lambda plant=plant: plant.run_gait(gait, 2), repeats))
        )
    return rows


def follow_rows(repeats: int) -> list[tuple[str, float, float]]:
    """(name, simulated s, wall s) of the main job, ``purcell-twin follow`` on the defaults (the twin,
    morison), including the characterisation of its primitives on the plant; headless, and recorded to
    an .rrd file (the cost of rerun logging)."""
    import tempfile

    import rerun as rr

    from purcell_twin.follow_run import run_follow

    params = config.load()
    headless = [run_follow(params)[0] for _ in range(repeats)]
    recorded = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            stream = rr.RecordingStream("purcell-twin", recording_id=f"bench-{k}")
            stream.set_sinks(rr.FileSink(f"{tmp}/run{k}.rrd"))
            recorded.append(run_follow(params, stream=stream)[0])
    sim = headless[0]["sim_time_s"] + headless[0]["characterisation_sim_time_s"]
    return [
        ("follow combined, twin morison (main job), headless", sim, min(r["wall_time_s"] for r in headless)),
        ("follow combined, twin morison, recorded to .rrd", sim, min(r["wall_time_s"] for r in recorded)),
    ]


def startup_s(repeats: int) -> tuple[float, float]:
    """Wall time (s) of the whole command ``purcell-twin follow`` in a new process: the first run with an
    empty numba cache (as after an install, the kernels compiled), then the best of later runs."""
    import os
    import subprocess
    import sys
    import tempfile

    command = [sys.executable, "-c", "from purcell_twin.cli import main; raise SystemExit(main(['follow']))"]
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as work:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}

        def once() -> None:
            subprocess.run(command, cwd=work, env=env, check=True, capture_output=True)

        cold = best_of(once, 1)
        warm = best_of(once, repeats)
    return cold, warm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = analytic_rows(args.repeats) + twin_rows(args.repeats) + follow_rows(args.repeats)
    bare = next(wall / sim for name, sim, wall in rows if name.startswith("bare"))
    print("| run | simulated (s) | wall (s) | x real time | throughput vs bare mj_step |")
    print("|---|---|---|---|---|")
    for name, sim, wall in rows:
        ratio = f"{bare / (wall / sim):.2f}" if not name.startswith("analytic") else "(other model)"
        print(f"| {name} | {sim:.0f} | {wall:.3f} | {sim / wall:.0f} | {ratio} |")
    walls = {name: wall for name, _, wall in rows}
    headless = next(w for n, w in walls.items() if n.endswith("headless"))
    recorded = next(w for n, w in walls.items() if n.endswith(".rrd"))
    print(f"\nrerun recording adds {100 * (recorded / headless - 1):.0f} % to the main job's wall time")
    cold, warm = startup_s(args.repeats)
    print(f"`purcell-twin follow` in a new process: {cold:.1f} s with an empty numba cache, {warm:.1f} s after")


if __name__ == "__main__":
    main()
