"""Augmented random search (Mania, Guy & Recht 2018, ARS V1-t) of a linear policy on PurcellSwimmer-v0, numpy only:
``python examples/rl/ars.py --seed S --out DIR`` trains, shows its progress, and writes DIR/policy.npz,
DIR/result.json (eval_speed_mps on an episode seeded apart from every training one, train_wall_s, ...),
DIR/learning_curve.png and DIR/gait_loop.png (the learned gait in shape space beside the follower's square),
through a run folder's manifest (purcell_twin.output.outputs: an existing DIR is refused unless --force, which
replaces only an earlier run's own files). Ctrl-C or SIGTERM stop the training with these outputs for the policy
reached (exit 130 or 143).

The policy sees the clock (sin and cos of 2 pi t / clock_period_s), the encoders and their rates, and the
float's heading from the motion capture, each over its observation bound, and a constant:
voltages = V_supply clip(M [features, 1], -1, 1). A linear map of the state alone has a fixed point where the
swimmer holds still; the clock makes it a one-harmonic gait (M's clock columns are each motor's cos and sin
coefficients), the encoder columns a PD that shapes it, and the heading a steering correction. The float's
position is left out: it grows along an episode, and a linear policy of it would drift.
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium as gym
import matplotlib
import mujoco
import numpy as np
from tqdm import tqdm

import purcell_twin.envs  # noqa: F401  (registers the environments)
from controllers.gaits import gait_from_params
from purcell_twin.output import outputs
from purcell_twin.settings import config
from twin import stop
from twin.errors import ConfigError, stop_status
from twin.twin_plant import TwinPlant

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)

ENV_ID = "purcell_twin.envs:PurcellSwimmer-v0"
FEATURES = (
    "clock_sin",
    "clock_cos",
    "encoder_rear_rad",
    "encoder_front_rad",
    "encoder_rear_rate_rad_s",
    "encoder_front_rate_rad_s",
    "float_sin_yaw",
)
EVAL_SEED_BASE = 2**31  # evaluation episodes are seeded from here up; training seeds are drawn below it
# the follower's translation: its square at its amplitude and period, in the sense that swims towards +x
SQUARE = {"gait.kind": "square", "gait.amplitude_rad": 1.4, "gait.period_s": 2.0, "gait.direction": "cw"}
SQUARE_CYCLES = 10
EXIT_CODES = {"interrupted": 130, "terminated": 143}


class LinearPolicy:
    """voltages = v_max clip(M [features / bounds, 1], -1, 1), the features picked from the observation by name."""

    def __init__(self, env, features=FEATURES):
        names = env.unwrapped.observation_names
        self.index = np.array([names.index(f) for f in features])
        self.scale = 1.0 / np.asarray(env.observation_space.high, dtype=float)[self.index]
        self.v_max = float(env.action_space.high[0])
        self.shape = (env.action_space.shape[0], len(features) + 1)

    def action(self, weights: np.ndarray, obs: np.ndarray) -> np.ndarray:
        x = np.append(obs[self.index] * self.scale, 1.0)
        return (self.v_max * np.clip(weights @ x, -1.0, 1.0)).astype(np.float32)


def rollout(env, policy: LinearPolicy, weights: np.ndarray, seed: int, token: stop.StopToken, record=False):
    """One episode: its return, its forward speed over the second half (m/s, past the start from rest), and with
    ``record`` the true joint angles, times and electrical energy at every step."""
    obs, info = env.reset(seed=seed)
    total, poses, times, joints, energy = 0.0, [info["pose"]], [info["time_s"]], [info["joint_angles_rad"]], [0.0]
    done = False
    while not done:
        token.check()
        obs, reward, terminated, truncated, info = env.step(policy.action(weights, obs))
        total += reward
        done = terminated or truncated
        poses.append(info["pose"])
        times.append(info["time_s"])
        if record:
            joints.append(info["joint_angles_rad"])
            energy.append(info["electrical_energy_j"])
    half = len(times) // 2
    speed = (poses[-1][0] - poses[half][0]) / (times[-1] - times[half])
    trace = {"t_s": np.array(times), "alpha_rad": np.array(joints), "energy_j": np.array(energy)} if record else {}
    return total, float(speed), trace


def train(args, env, policy: LinearPolicy, weights: np.ndarray, token: stop.StopToken, history: list[dict]) -> None:
    """ARS V1-t: each iteration N directions delta, both signs rolled out on the iteration's seed, the b best
    directions (by the larger of their two returns) move M by alpha / (b sigma_R) sum (r+ - r-) delta, in place
    in ``weights`` (so that a stopped training leaves the weights reached, ``history`` ending there)."""
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    bar = tqdm(range(args.iterations), desc="ARS", unit="it", disable=not sys.stderr.isatty() and not args.progress)
    try:
        for it in bar:
            if time.perf_counter() - start > args.time_limit_s:
                break
            seed = int(rng.integers(EVAL_SEED_BASE))
            deltas = rng.standard_normal((args.directions, *policy.shape))
            returns = np.array(
                [
                    [rollout(env, policy, weights + sign * args.noise * d, seed, token)[0] for sign in (1, -1)]
                    for d in deltas
                ]
            )
            best = np.argsort(-returns.max(axis=1))[: args.top]
            sigma = returns[best].std() or 1.0
            weights += (
                args.step_size
                / (args.top * sigma)
                * np.tensordot(returns[best, 0] - returns[best, 1], deltas[best], axes=1)
            )
            _, speed, _ = rollout(env, policy, weights, seed, token)
            steps = env.unwrapped.max_steps
            history.append(
                {
                    "iteration": it + 1,
                    "wall_s": time.perf_counter() - start,
                    "mean_reward_per_step": float(returns.mean() / steps),
                    "speed_mps": speed,
                }
            )
            bar.set_postfix(speed_cm_s=f"{100 * speed:.2f}")
    finally:
        bar.close()


def square_loop(params) -> tuple[np.ndarray, float]:
    """The follower's square (A = 1.4 rad, T = 2 s, towards +x) run on the twin: its true joint loop over the last
    cycle and its forward speed over the second half of the cycles (m/s), measured as the policy's is."""
    square = config.apply(params, dotted={**SQUARE, "gait.cycles": SQUARE_CYCLES})
    gait = gait_from_params(square)
    traj = TwinPlant(square).run_gait(gait, SQUARE_CYCLES)
    half = np.searchsorted(traj.t, traj.t[-1] / 2)
    speed = float(np.hypot(*(traj.pose[-1, :2] - traj.pose[half, :2])) / (traj.t[-1] - traj.t[half]))
    last = traj.t >= traj.t[-1] - gait.period_s - 1e-9
    return traj.alpha[last], speed


def draw_curve(history: list[dict], path_writer) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    it = [h["iteration"] for h in history]
    ax.plot(it, [100 * h["speed_mps"] for h in history], label="policy's forward speed, second half (cm/s)")
    ax.plot(it, [100 * h["mean_reward_per_step"] for h in history], label="mean reward of the rollouts (cm/s)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("cm/s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path_writer("learning_curve.png", fig)


def draw_loops(trace: dict, clock_period_s: float, square_alpha: np.ndarray, limit: float, path_writer) -> None:
    last = trace["t_s"] >= trace["t_s"][-1] - 2 * clock_period_s - 1e-9
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.5), sharex=True, sharey=True)
    axes[0].plot(*trace["alpha_rad"][last].T, color="tab:blue")
    axes[0].set_title(f"learned gait, last {2 * clock_period_s:g} s (at the step ends)")
    axes[1].plot(*square_alpha.T, color="tab:orange")
    axes[1].set_title("the follower's square (1.4 rad, 2 s, cw), last cycle")
    for ax in axes:
        ax.set_xlabel("alpha1, rear (rad)")
        ax.set_xlim(-limit, limit)
        ax.set_ylim(-limit, limit)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("alpha2, front (rad)")
    path_writer("gait_loop.png", fig)


def loop_summary(alpha: np.ndarray) -> dict:
    """The loop's extent per joint (rad, peak to peak) and the area it encloses (rad^2, signed: positive
    counter-clockwise), by the shoelace formula over the samples."""
    x, y = alpha[:, 0], alpha[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return {"peak_to_peak_rad": np.ptp(alpha, axis=0).tolist(), "area_rad2": area}


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0, help="seed of the search and of its training episodes")
    parser.add_argument("--out", required=True, help="the run folder (refused if it is a file or holds others' files)")
    parser.add_argument("--force", action="store_true", help="replace an earlier run's own files in --out")
    parser.add_argument("--iterations", type=int, default=60, help="ARS iterations at most (default 60)")
    parser.add_argument("--time-limit-s", type=float, default=540.0, help="training wall-time budget, s (540)")
    parser.add_argument("--directions", type=int, default=8, help="directions per iteration N (8)")
    parser.add_argument("--top", type=int, default=4, help="best directions used b (4)")
    parser.add_argument("--step-size", type=float, default=0.05, help="step size alpha (0.05)")
    parser.add_argument("--noise", type=float, default=0.05, help="exploration noise nu (0.05)")
    parser.add_argument("--episode-s", type=float, default=10.0, help="training episode length, s (10)")
    parser.add_argument("--eval-episode-s", type=float, default=20.0, help="evaluation episode length, s (20)")
    parser.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    args = parser.parse_args(argv)
    for name in ("iterations", "directions", "top"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1")
    if args.top > args.directions:
        parser.error("--top must not exceed --directions")
    for name in ("step_size", "noise", "episode_s", "eval_episode_s", "time_limit_s"):
        if not getattr(args, name) > 0:
            parser.error(f"--{name.replace('_', '-')} must be positive")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse(argv)
    token = stop.StopToken()
    previous = stop.install(token)
    try:
        out = outputs.prepare(args.out, args.force, ["python", "examples/rl/ars.py", *argv])
        env = gym.make(ENV_ID, episode_s=args.episode_s)
        evaluation = gym.make(ENV_ID, episode_s=args.eval_episode_s)
    except ConfigError as exc:
        print(f"ars: error: {exc}", file=sys.stderr)
        return 2
    policy, history, status = LinearPolicy(env), [], "completed"
    start = time.perf_counter()
    weights = np.zeros(policy.shape)
    try:
        train(args, env, policy, weights, token, history)
    except KeyboardInterrupt as exc:
        status = stop_status(exc)
        print(f"ars: {status}; writing the outputs for the policy reached", file=sys.stderr)
    train_wall = time.perf_counter() - start
    token.requested = None  # the outputs are written whatever stopped the training (a second Ctrl-C still raises)
    try:
        write_outputs(args, out, evaluation, policy, weights, history, status, train_wall, token)
    finally:
        stop.uninstall(previous)
        env.close()
        evaluation.close()
    return EXIT_CODES.get(status, 0)


def write_outputs(args, out, evaluation, policy, weights, history, status, train_wall, token) -> None:
    def figure(relative: str, fig) -> None:
        try:
            out.write_whole(relative, lambda fh: fig.savefig(fh, format="png", dpi=120, bbox_inches="tight"))
        finally:
            plt.close(fig)

    out.write_whole("policy.npz", lambda fh: np.savez(fh, weights=weights, features=np.array(FEATURES)))
    seed = EVAL_SEED_BASE + args.seed
    eval_return, eval_speed, trace = rollout(evaluation, policy, weights, seed, token, record=True)
    _, initial_speed, _ = rollout(evaluation, policy, np.zeros(policy.shape), seed, token)
    params = evaluation.unwrapped.params
    square_alpha, square_speed = square_loop(params)
    unwrapped = evaluation.unwrapped
    half = len(trace["t_s"]) // 2
    energy = trace["energy_j"][-1] - trace["energy_j"][half]
    distance = eval_speed * (trace["t_s"][-1] - trace["t_s"][half])
    mass = mujoco.mj_getTotalmass(unwrapped.plant.model)
    result = {
        "status": status,
        "env": ENV_ID,
        "seed": args.seed,
        "eval_seed": seed,
        "eval_speed_mps": eval_speed,
        "eval_return": eval_return,
        "eval_episode_s": args.eval_episode_s,
        "eval_mean_power_w": energy / (trace["t_s"][-1] - trace["t_s"][half]),
        "eval_cost_of_transport": energy / (mass * 9.80665 * distance) if distance > 0 else None,
        "initial_eval_speed_mps": initial_speed,
        "train_wall_s": train_wall,
        "iterations": len(history),
        "rollouts": len(history) * (2 * args.directions + 1),
        "settings": {k: getattr(args, k) for k in ("directions", "top", "step_size", "noise", "episode_s")},
        "control_step_s": unwrapped.dt,
        "clock_period_s": unwrapped.clock_period_s,
        "features": list(FEATURES),
        "learned_loop": loop_summary(trace["alpha_rad"][trace["t_s"] >= trace["t_s"][-1] - unwrapped.clock_period_s]),
        "square": {**SQUARE, "speed_mps": square_speed, "loop": loop_summary(square_alpha)},
        "history": history,
    }
    out.write_json("result.json", result)
    if history:
        draw_curve(history, figure)
    draw_loops(trace, unwrapped.clock_period_s, square_alpha, unwrapped.limit_rad + 0.1, figure)
    print(
        f"ars: {status}; {len(history)} iterations in {train_wall:.0f} s; the policy swims {100 * eval_speed:.2f} cm/s "
        f"on seed {seed} (from rest: {100 * initial_speed:.2f}; the square {100 * square_speed:.2f})"
    )


if __name__ == "__main__":
    sys.exit(main())
