"""Throughput benchmark: each plant against baselines measured in the same run (a bare mj_step loop on the
twin's model, Gymnasium's Swimmer-v5 with random actions), the speed-up of two worker processes over one,
and the start-up of the main command; prints a Markdown table and writes the figures as JSON (--json)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from readme_block import replace_block

from controllers.gaits import gait_from_params
from purcell_twin.runs.pool import run_pool
from purcell_twin.settings import config
from twin.analytic import AnalyticModel


def best_of(fn, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls, s (the least disturbed by the shared machine)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def analytic_rows(repeats: int) -> list[tuple]:
    """(key, name, simulated s, wall s, step s) of the analytic model, 10 cycles of the default square."""
    params = config.load(dotted={"gait.cycles": 10})
    gait = gait_from_params(params)
    rows = []
    for regime, key in (("inertial", "analytic_rtf"), ("stokes", "analytic_stokes_rtf")):
        model = AnalyticModel(config.apply(params, dotted={"sim.regime": regime}))
        model.simulate(gait, 1)  # compile and warm up
        wall = best_of(lambda model=model: model.simulate(gait, 10), repeats)
        rows.append((key, f"analytic {regime}, 10 x 4 s square", 10 * gait.period_s, wall, None))
    return rows


def twin_gait(hydro: str, cycles: int) -> float:
    """Wall time (s) of the twin running ``cycles`` of the default square gait (a worker's job)."""
    from twin.twin_plant import TwinPlant

    params = config.load(dotted={"hydro.model": hydro})
    plant = TwinPlant(params)
    start = time.perf_counter()
    plant.run_gait(gait_from_params(params), cycles)
    return time.perf_counter() - start


def twin_rows(repeats: int) -> list[tuple]:
    """The twin (default step, PD at 200 Hz) in every hydro mode with its compiled physics steps, the Python
    reference loop, and a bare mj_step loop on its model."""
    import mujoco

    from twin.twin_plant import TwinPlant

    params = config.load()
    gait = gait_from_params(params)
    cycles = 10  # 40 s simulated, about a tenth of a second of wall time: long enough to time steadily
    duration = cycles * gait.period_s
    step = params.sim.timestep_s
    bare = TwinPlant(config.apply(params, dotted={"hydro.model": "native"}))
    voltages = bare.run_gait(gait, cycles, record_every=1).extra["voltage"]  # the PD's, every control period
    start = (bare.data.qpos.copy(), bare.data.qvel.copy())
    per_period = bare.steps_per_control

    def bare_loop():
        """MuJoCo's own loop (``nstep``) over each control period, the motors on the twin's recorded voltages:
        the same model, step and motion as the twin's rows, without its PD, encoders and record."""
        bare.data.qpos[:], bare.data.qvel[:] = start
        for voltage in voltages:
            bare.data.ctrl[bare.act] = voltage
            mujoco.mj_step(bare.model, bare.data, nstep=per_period)

    rows = [("bare_mj_step_rtf", "bare mj_step loop (native model)", duration, best_of(bare_loop, repeats), step)]
    cases = [(model, "compiled", f"twin_{model}_rtf") for model in ("native", "native_complete", "morison")]
    for model, loop, key in [*cases, ("morison", "python", "twin_morison_python_rtf")]:
        plant = TwinPlant(config.apply(params, dotted={"hydro.model": model, "sim.loop": loop}))
        plant.run_gait(gait, 1)  # compile and warm up
        wall = best_of(lambda plant=plant: plant.run_gait(gait, cycles), repeats)
        rows.append((key, f"twin {model}, {loop} steps, PD and encoders", duration, wall, step))
    return rows


def gym_rows(repeats: int) -> list[tuple]:
    """Gymnasium's Swimmer-v5 (``gymnasium.make``) stepped with random actions; none without gymnasium."""
    try:
        import gymnasium as gym
    except ImportError:
        return []
    env = gym.make("Swimmer-v5")
    env.reset(seed=0)
    env.action_space.seed(0)
    steps = 2000

    def loop():
        for _ in range(steps):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()

    loop()  # warm up
    wall = best_of(loop, repeats)
    dt = env.unwrapped.dt
    return [
        ("gym_swimmer_rtf", "Gymnasium Swimmer-v5, random actions", steps * dt, wall, env.unwrapped.model.opt.timestep)
    ]


ENV_ID = "purcell_twin.envs:PurcellSwimmer-v0"
ENV_STEPS = 800  # 80 s simulated at the default 0.1 s control step, as Swimmer-v5's 2000 steps of 0.04 s
VECTOR_ENVS = 2
RANDOMIZED = {"hydro.C_D": (1.5, 2.5), "fluid.current_x_mps": (-0.01, 0.01)}
RESETS = 200


def env_rows(repeats: int) -> tuple[list[tuple], float]:
    """PurcellSwimmer-v0 (``gymnasium.make``) stepped with random voltages at its default control step, alone and
    as VECTOR_ENVS twins in Gymnasium's sync vector environment (``make_vec``), like Swimmer-v5's row; and its
    reset with randomised hydrodynamics and current (ms, the median of RESETS); none without gymnasium."""
    try:
        import gymnasium as gym

        import purcell_twin.envs  # noqa: F401  (registers the environments)
    except ImportError:
        return [], float("nan")
    env = gym.make(ENV_ID)
    vector = gym.make_vec(ENV_ID, num_envs=VECTOR_ENVS, vectorization_mode="sync")
    env.reset(seed=0)
    vector.reset(seed=0)
    env.action_space.seed(0)
    vector.action_space.seed(0)

    def single():
        for _ in range(ENV_STEPS):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()

    def vectorised():  # the vector environment resets its own ended episodes
        for _ in range(ENV_STEPS // VECTOR_ENVS):
            vector.step(vector.action_space.sample())

    single()  # warm up
    vectorised()
    dt, step = env.unwrapped.dt, env.unwrapped.params.sim.timestep_s
    simulated = ENV_STEPS * dt  # the vector environment's steps advance VECTOR_ENVS twins each
    rows = [
        ("env_swimmer_rtf", "PurcellSwimmer-v0, random voltages", simulated, best_of(single, repeats), step),
        (
            "env_swimmer_sync_rtf",
            f"PurcellSwimmer-v0, {VECTOR_ENVS} in Gymnasium's sync vector env",
            simulated,
            best_of(vectorised, repeats),
            step,
        ),
    ]
    randomized = gym.make(ENV_ID, randomize=RANDOMIZED)
    resets = []
    for seed in range(RESETS):
        start = time.perf_counter()
        randomized.reset(seed=seed)
        resets.append(time.perf_counter() - start)
    for e in (env, vector, randomized):
        e.close()
    return rows, 1e3 * float(sorted(resets)[RESETS // 2])


def follow_rows(repeats: int) -> list[tuple]:
    """The main job, ``purcell-twin follow`` on the defaults, characterisation included; headless, and
    recorded to an .rrd file (the cost of rerun logging)."""
    import rerun as rr

    from purcell_twin.runs.follow_run import forget_library, run_follow

    params = config.load()

    def anew(**kwargs) -> dict:  # characterisation included, as in a new process (a process keeps its last library)
        forget_library()
        return run_follow(params, **kwargs)[0]

    headless = [anew() for _ in range(repeats)]
    recorded = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            stream = rr.RecordingStream("purcell-twin", recording_id=f"bench-{k}")
            stream.set_sinks(rr.FileSink(f"{tmp}/run{k}.rrd"))
            recorded.append(anew(stream=stream))
    sim = headless[0]["sim_time_s"] + headless[0]["characterisation_sim_time_s"]
    step = params.sim.timestep_s
    return [
        (
            "follow_rtf",
            "follow combined, twin morison (main job), headless",
            sim,
            min(r["wall_time_s"] for r in headless),
            step,
        ),
        (
            "follow_rrd_rtf",
            "follow combined, twin morison, recorded to .rrd",
            sim,
            min(r["wall_time_s"] for r in recorded),
            step,
        ),
    ]


PARALLEL_JOBS, PARALLEL_CYCLES = 8, 40  # eight twins of 160 s simulated each, about 0.3 s of wall time apiece


def parallel_speedup(repeats: int) -> float:
    """Throughput of two worker processes over one, on independent twins (morison)."""
    work = {k: (twin_gait, "morison", PARALLEL_CYCLES) for k in range(PARALLEL_JOBS)}
    run_pool({0: (twin_gait, "morison", 1)}, 1)  # compile into the cache before timing
    one = best_of(lambda: run_pool(work, 1), repeats)
    two = best_of(lambda: run_pool(work, 2), repeats)
    return one / two


def thread_speedup(repeats: int) -> float:
    """Throughput of two threads over one, on independent twins (morison) in one process: the compiled
    control loop releases the GIL, the Python between its batches holds it."""
    from concurrent.futures import ThreadPoolExecutor

    twin_gait("morison", 1)  # compile before timing

    def run(threads: int) -> None:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda _: twin_gait("morison", PARALLEL_CYCLES), range(PARALLEL_JOBS)))

    return best_of(lambda: run(1), repeats) / best_of(lambda: run(2), repeats)


def sweep_speedup() -> float:
    """Wall time of a sweep (8 analytic follow runs) on one worker over that on two."""
    sweep = Path(__file__).parents[1] / "examples" / "bench_sweep.toml"
    command = [sys.executable, "-m", "purcell_twin.cli", "sweep", str(sweep)]
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            start = time.perf_counter()
            out = f"{tmp}/w{workers}"
            subprocess.run([*command, "--workers", str(workers), "--out", out], check=True, capture_output=True)
            walls.append(time.perf_counter() - start)
    return walls[0] / walls[1]


def startup_s(repeats: int) -> tuple[float, float]:
    """Wall time (s) of the whole command ``purcell-twin follow`` in a new process: the first run with an
    empty numba cache (as after an install, the kernels compiled), then the best of later runs."""
    command = [sys.executable, "-m", "purcell_twin.cli", "follow"]
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as work:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}

        def once() -> None:
            subprocess.run(command, cwd=work, env=env, check=True, capture_output=True)

        cold = best_of(once, 1)
        warm = best_of(once, repeats)
    return cold, warm


# the speed targets of the speed-and-scale issue: (figure, bound, what it is)
TARGETS = (
    ("twin_morison_rtf", 600.0, "the full twin (morison, PD, encoders) at the default step, x real time"),
    ("twin_morison_vs_gym", 0.8, "the same against Gymnasium's Swimmer-v5"),
    ("twin_native_vs_bare", 0.8, "`native` against a bare mj_step loop on its model and step"),
    ("follow_rtf", 300.0, "the main job, characterisation included, x real time"),
    ("analytic_rtf", 500.0, "the analytic model, x real time"),
    ("parallel_speedup_2_workers", 1.8, "2 worker processes against one"),
    ("env_swimmer_vs_gym", 0.8, "PurcellSwimmer-v0 (default control step) against Swimmer-v5, simulated s per wall s"),
)
AT_MOST = (("env_reset_randomized_ms", 10.0, "PurcellSwimmer-v0's reset with randomised hydrodynamics, ms"),)


def target_lines(figures: dict) -> list[str]:
    """The targets as a table, each verdict computed from this run's figures, and what bounds the first."""
    lines = ["| target | bound | measured | met |", "|---|---|---|---|"]
    for key, bound, what in TARGETS:
        value = figures[key]
        lines.append(f"| {what} | {bound:g} | {value:.2f} | {'yes' if value >= bound else 'no'} |")
    for key, bound, what in AT_MOST:
        value = figures[key]
        lines.append(f"| {what} | at most {bound:g} | {value:.2f} | {'yes' if value <= bound else 'no'} |")
    bare, twin = figures["bare_mj_step_rtf"], figures["twin_morison_rtf"]
    lines.append(
        f"\nAt the default step a bare `mj_step` loop on the twin's model (MuJoCo's fluid on) runs at {bare:.0f}x "
        f"real time; the full `morison` twin, MuJoCo's fluid off and its own hydrodynamics, added mass, PD, "
        f"encoders and record on, runs at {twin / bare:.2f} of that."
    )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--write", type=Path, help="replace the benchmark block between the markers in this file")
    args = parser.parse_args()
    rows = analytic_rows(args.repeats) + twin_rows(args.repeats)
    gym = gym_rows(args.repeats)
    envs, reset_ms = env_rows(args.repeats)  # right after Swimmer-v5: their ratio is of two moments of one load
    rows += gym + envs + follow_rows(args.repeats)
    rtf = {key: sim / wall for key, _, sim, wall, _ in rows}
    lines = [
        "| run | step (ms) | simulated (s) | wall (s) | x real time | vs bare mj_step | vs Swimmer-v5 |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, name, sim, wall, step in rows:
        bare = f"{rtf[key] / rtf['bare_mj_step_rtf']:.2f}" if key.startswith(("twin", "env", "follow", "bare")) else "-"
        gym = f"{rtf[key] / rtf['gym_swimmer_rtf']:.2f}" if "gym_swimmer_rtf" in rtf else "(gymnasium not installed)"
        shown = "-" if step is None else f"{step * 1e3:g}"
        lines.append(f"| {name} | {shown} | {sim:.0f} | {wall:.3f} | {rtf[key]:.0f} | {bare} | {gym} |")
    figures = {
        **rtf,
        "timestep_s": {key: step for key, *_, step in rows},
        "parallel_speedup_2_workers": parallel_speedup(args.repeats),
        "thread_speedup_2_threads": thread_speedup(args.repeats),
        "sweep_speedup_2_workers": sweep_speedup(),
        "rrd_overhead": rtf["follow_rtf"] / rtf["follow_rrd_rtf"] - 1,
        "twin_morison_vs_gym": rtf["twin_morison_rtf"] / rtf.get("gym_swimmer_rtf", float("nan")),
        "twin_native_vs_bare": rtf["twin_native_rtf"] / rtf["bare_mj_step_rtf"],
        "env_swimmer_vs_gym": rtf.get("env_swimmer_rtf", float("nan")) / rtf.get("gym_swimmer_rtf", float("nan")),
        "env_reset_randomized_ms": reset_ms,
    }
    figures["startup_cold_s"], figures["startup_warm_s"] = startup_s(args.repeats)
    lines += [
        "",
        f"Rerun recording adds {100 * figures['rrd_overhead']:.0f} % to the main job's wall time. Two worker "
        f"processes give {figures['parallel_speedup_2_workers']:.2f}x the throughput of one on independent twins "
        f"(two threads in one process {figures['thread_speedup_2_threads']:.2f}x) and "
        f"{figures['sweep_speedup_2_workers']:.2f}x on a sweep. `purcell-twin follow` in a new process takes "
        f"{figures['startup_cold_s']:.1f} s with an empty numba cache (as after an install) and "
        f"{figures['startup_warm_s']:.1f} s after.",
        "",
        f"The Gymnasium environment PurcellSwimmer-v0 runs at {figures['env_swimmer_vs_gym']:.2f}x Swimmer-v5's "
        f"simulated time per wall second at its default 0.1 s control step ({figures['env_swimmer_rtf']:.0f}x real "
        f"time against the gait runs' {figures['twin_morison_rtf']:.0f}x: each step is one compiled call of 20 PD "
        f"periods, the policy's Python between them), {VECTOR_ENVS} in Gymnasium's sync vector environment at "
        f"{figures['env_swimmer_sync_rtf'] / figures['env_swimmer_rtf']:.2f}x one, and resets with randomised "
        f"hydrodynamics and current (no model compiled) in {figures['env_reset_randomized_ms']:.1f} ms.",
    ]
    lines += ["", *target_lines(figures)]
    block = "\n".join(lines)
    print(block)
    if args.write:
        replace_block(args.write, "bench", block)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
