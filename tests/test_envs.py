"""The Gymnasium environments (issue #25): Gymnasium's checker, seeded reproducibility, the motion capture's
delay against the truth, voltages reaching the motors unchanged, the twin's record and the motion capture's samples
as the steps read them, randomisation in place, bad keyword arguments, rendering and vectorisation; a short ARS run
that learns (slow)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import purcell_twin.envs  # noqa: F401  (registers the environments)
from controllers.gaits import gait_from_params
from purcell_twin.envs.render import NoOpenGL
from purcell_twin.settings import config
from twin import twin_plant
from twin.coefficients import element_coefficients
from twin.errors import ConfigError, SimulationDiverged
from twin.mocap import MotionCapture
from twin.params import Mocap

SWIMMER, PATH_FOLLOW = "purcell_twin.envs:PurcellSwimmer-v0", "purcell_twin.envs:PurcellPathFollow-v0"
ROOT = Path(__file__).resolve().parents[1]


def episode(env, seed: int, steps: int, action_seed: int = 0):
    """Observations, rewards and true poses of ``steps`` steps of random actions after reset(seed)."""
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    low, high = env.action_space.low, env.action_space.high
    observations, rewards, poses = [obs], [], [info["pose"]]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(low, high).astype(np.float32))
        observations.append(obs)
        rewards.append(reward)
        poses.append(info["pose"])
        assert not (terminated or truncated)
    return np.array(observations), np.array(rewards), np.array(poses)


@pytest.mark.parametrize("env_id", [SWIMMER, PATH_FOLLOW])
def test_gymnasiums_checker_passes(env_id):
    """check_env (spaces, seeding, step and reset conventions); rendering is tested on its own below."""
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.dt == pytest.approx(0.1)
    assert len(env.unwrapped.observation_names) == env.observation_space.shape[0]
    env.close()


def test_the_same_seed_gives_the_same_episode_to_the_bit_and_another_seed_another():
    env = gym.make(SWIMMER, randomize={"hydro.C_D": (1.5, 2.5)}, **{"mocap.loss": 0.2})
    first = episode(env, 7, 20)
    again = episode(env, 7, 20)
    other = episode(env, 8, 20)
    for a, b in zip(first, again):
        assert np.array_equal(a, b)
    assert not np.array_equal(first[0], other[0])
    env.close()


def test_the_motion_capture_part_is_the_truth_delayed_by_the_configured_delay():
    """With the noise off, the observed float pose at time t is the true pose at t - mocap.delay_s (0.3 s, three
    control steps earlier), and the velocity the difference of the two newest samples over their 0.1 s."""
    env = gym.make(SWIMMER, reset_noise=0.0, **{"mocap.delay_s": 0.3, "mocap.noise_m": 0.0, "mocap.noise_rad": 0.0})
    obs, rewards, poses = episode(env, 0, 12)
    lag = 3
    for k in range(lag + 1, len(obs)):
        named = dict(zip(env.unwrapped.observation_names, obs[k].astype(float)))
        x, y, c, s = (named[f"float_{n}"] for n in ("x_m", "y_m", "cos_yaw", "sin_yaw"))
        vx, vy = named["float_vx_mps"], named["float_vy_mps"]
        truth = poses[k - lag]
        np.testing.assert_allclose([x, y, c, s], [*truth[:2], np.cos(truth[2]), np.sin(truth[2])], atol=1e-6)
        np.testing.assert_allclose([vx, vy], (truth[:2] - poses[k - lag - 1][:2]) / 0.1, rtol=1e-5, atol=1e-6)
    env.close()


def test_the_voltage_action_reaches_the_motors_unchanged_and_the_compiled_loop_equals_pythons():
    """The twin's recorded voltage at every step is the action (float32 to float64, clipped only beyond the
    supply); the compiled loop's open-loop voltages give the Python loop's record to the last bit."""
    records = {}
    for loop in ("compiled", "python"):
        env = gym.make(SWIMMER, **{"sim.loop": loop})
        env.reset(seed=1)
        rng = np.random.default_rng(3)
        actions = [rng.uniform(-6, 6, 2).astype(np.float32) for _ in range(10)] + [np.float32([7.5, -9.0])]
        for action in actions:
            *_, info = env.step(action)
            recorded = env.unwrapped.plant.trajectory().extra["voltage"][-1]
            assert np.array_equal(recorded, np.clip(action.astype(float), -6.0, 6.0))
            assert np.array_equal(info["voltage_v"], recorded)
        records[loop] = env.unwrapped.plant.trajectory()
        assert env.unwrapped.plant.loop == loop
        env.close()
    compiled, python = records["compiled"], records["python"]
    for key in ("t", "pose", "velocity", "alpha", "alpha_ref"):
        assert np.array_equal(getattr(compiled, key), getattr(python, key)), key
    for key in ("voltage", "current", "electrical_energy_j"):
        assert np.array_equal(compiled.extra[key], python.extra[key]), key


def test_the_record_holds_every_steps_end_past_its_first_room_and_a_reset_starts_it_anew():
    """The twin's record (TwinPlant.trajectory) over more steps than its first room (twin_plant.RECORD_ROWS
    samples): the reset's sample and every step's end, as the steps' info gave them; a trajectory taken is a
    copy that a reset and later steps leave as it was; a reset starts the record anew."""
    env = gym.make(SWIMMER, episode_s=40.0)
    _, info = env.reset(seed=3)
    plant, rng = env.unwrapped.plant, np.random.default_rng(0)
    times, poses = [info["time_s"]], [info["pose"]]
    for _ in range(twin_plant.RECORD_ROWS + 20):
        *_, info = env.step(rng.uniform(-6, 6, 2).astype(np.float32))
        times.append(info["time_s"])
        poses.append(info["pose"])
    record = plant.trajectory()
    assert np.array_equal(record.t, times) and np.array_equal(record.pose, poses)
    env.reset(seed=4)
    *_, info = env.step(np.zeros(2, dtype=np.float32))
    assert np.array_equal(record.t, times) and np.array_equal(record.pose, poses)
    assert np.array_equal(plant.trajectory().t, [0.0, info["time_s"]])
    env.close()


def test_the_motion_capture_gives_the_samples_captured_since_that_have_arrived():
    """MotionCapture.received (which the environments' motion capture reads at every step) against its definition:
    captured at or after ``since_s``, not lost, and its capture time plus the delay at most ``now_s``."""
    settings = Mocap(rate_hz=10.0, delay_s=0.25, loss=0.3, seed=4)
    capture = MotionCapture(settings)
    t = np.linspace(0.0, 3.0, 31)
    capture.observe(t, np.column_stack([t, -t, 0.1 * t]))
    times, arrived, poses = np.array(capture.capture_t), np.array(capture.arrived), np.array(capture.pose)
    assert 0 < arrived.sum() < len(arrived)
    for now in np.arange(0.0, 3.5, 0.05):
        for since in (-np.inf, *np.arange(0.0, 3.5, 0.15)):
            got_t, got_poses = capture.received(now, since_s=since)
            wanted = arrived & (times >= since - 1e-9) & (times + settings.delay_s <= now + 1e-9)
            assert np.array_equal(got_t, times[wanted]) and np.array_equal(got_poses, poses[wanted].reshape(-1, 3))


def test_randomisation_draws_within_its_ranges_in_place_and_gives_a_fresh_models_dynamics(monkeypatch):
    """Every reset draws within the ranges (a different draw each time); the plant's coefficient table and
    current are rewritten without compiling a model; and an episode with a draw equals, to the bit, one on a
    twin built with those values (no reset noise, no mocap noise: the generator's other draws differ)."""
    ranges = {"hydro.C_D": (1.5, 2.5), "fluid.current_x_mps": (-0.01, 0.01)}
    quiet = {"reset_noise": 0.0, "mocap.noise_m": 0.0, "mocap.noise_rad": 0.0}
    env = gym.make(SWIMMER, randomize=ranges, **quiet)
    plant = env.unwrapped.plant
    monkeypatch.setattr(twin_plant, "compile_model", lambda *_: pytest.fail("a reset compiled a model"))
    draws = []
    for seed in range(4):
        _, info = env.reset(seed=seed)
        drawn = info["randomized"]
        for path, (low, high) in ranges.items():
            assert low <= drawn[path] <= high
        assert plant.hook.table.tolist() == element_coefficients(plant.params).table.tolist()
        assert plant.hook.current[0] == plant.model.opt.wind[0] == drawn["fluid.current_x_mps"]
        draws.append(tuple(drawn.values()))
    assert len(set(draws)) == 4
    monkeypatch.undo()
    randomised = episode(env, 2, 10)
    _, info = env.reset(seed=2)
    fixed = gym.make(SWIMMER, overrides=info["randomized"], **quiet)
    for a, b in zip(randomised, episode(fixed, 2, 10)):
        assert np.array_equal(a, b)
    still = gym.make(SWIMMER, **quiet)
    assert not np.array_equal(randomised[2], episode(still, 2, 10)[2])  # the draw changed the motion
    for e in (env, fixed, still):
        e.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"hydro.C_DD": 1.0}, "unknown key 'hydro.C_DD'"),
        ({"hydro.C_D": 9.0}, r"hydro.C_D = 9.0 is out of range: valid \[0, 5\]"),
        ({"episode_s": -1.0}, r"episode_s = -1.0: valid \[0, 100000\] s"),
        ({"episode_s": 1e9}, r"episode_s = 1000000000.0: valid \[0, 100000\] s"),
        ({"episode_s": 0.05}, r"episode_s = 0.05 s: valid a whole number of control steps"),
        ({"control_step_s": 0.0123}, r"control_step_s = 0.0123 s: valid a whole number of PD periods"),
        ({"sim.timestep_s": 0.003}, r"sim.timestep_s = 0.003 s must divide the PD period"),
        ({"randomize": {"geometry.link_height_m": (0.01, 0.03)}}, "held by the compiled model"),
        ({"randomize": {"hydro.C_D": (1.0, 7.0)}}, r"hydro.C_D = 7.0 is out of range: valid \[0, 5\]"),
        ({"randomize": {"hydro.C_D": (2.0, 1.0)}}, "low must not exceed high"),
        ({"action_mode": "torque"}, "valid choices are voltage, joint_target"),
        ({"speed": 1.0}, "unknown keyword argument 'speed'"),
    ],
)
def test_bad_keyword_arguments_are_one_error_naming_the_field_and_its_range(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        gym.make(SWIMMER, **kwargs)


def test_joint_targets_are_tracked_by_the_pd_and_a_path_is_followed_from_its_first_waypoint():
    env = gym.make(PATH_FOLLOW, path=[[0.2, 0.1], [1.2, 0.1]], action_mode="joint_target", reset_noise=0.0)
    _, info = env.reset(seed=0)
    assert np.array_equal(info["pose"], [0.2, 0.1, 0.0])
    target = np.float32([0.5, -0.3])
    for _ in range(10):
        *_, info = env.step(target)
    encoders = env.unwrapped.plant.encoder.read(info["joint_angles_rad"])
    np.testing.assert_allclose(encoders, target, atol=0.01)
    env.close()


def test_the_squares_joint_targets_swim_a_short_path_to_its_end():
    """The follower's translation square (1.4 rad, 2 s, cw: towards +x) as joint targets, the clock (the cycle
    mean's window) at its period: the cycle mean makes progress along a 0.3 m path, within 3 cm of it (the
    prototype veers), until it passes the end (terminated, reached_end)."""
    square = config.load(dotted={"gait.amplitude_rad": 1.4, "gait.period_s": 2.0, "gait.direction": "cw"})
    gait = gait_from_params(square)
    path = [[0.0, 0.0], [0.3, 0.0]]
    env = gym.make(PATH_FOLLOW, path=path, action_mode="joint_target", reset_noise=0.0, clock_period_s=2.0)
    _, info = env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        target = gait(np.array(info["time_s"] + env.unwrapped.dt))[0].astype(np.float32)
        _, _, terminated, truncated, info = env.step(target)
        assert abs(info["cycle_mean_error_m"]) < 0.03
    assert terminated and info.get("reached_end") and info["progress_m"] == pytest.approx(0.3)
    assert 8.0 < info["time_s"] < 16.0  # 0.3 m at about 3 cm/s
    env.close()


def test_leaving_the_pool_or_diverging_terminates_and_the_time_limit_truncates(monkeypatch):
    env = gym.make(SWIMMER, start_pose=(1.85, 0.0, 0.0), reset_noise=0.0, episode_s=0.3)
    env.reset(seed=0)
    *_, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and not truncated and info["left_pool"]  # 1.85 m: within half the swimmer of the wall
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2, dtype=np.float32))
    env = gym.make(SWIMMER, episode_s=0.3)
    env.reset(seed=0)
    ends = [env.step(np.zeros(2, dtype=np.float32))[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]
    env.reset(seed=0)

    def diverge(*_, **__):
        raise SimulationDiverged("twin diverged", 0.1)

    monkeypatch.setattr(env.unwrapped.plant, "advance", diverge)
    _, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and not truncated and reward == 0.0 and "twin diverged" in info["diverged"]


def test_without_an_opengl_context_rendering_is_one_clear_error(monkeypatch):
    def no_context(*_):
        raise mujoco.FatalError("an OpenGL platform library has not been loaded into this process")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    env = gym.make(SWIMMER, render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(NoOpenGL, match="needs an OpenGL context.*MUJOCO_GL=egl"):
        env.render()
    env.close()
    assert "plant" not in vars(env.unwrapped)  # close() let the model and its data go


@pytest.mark.slow
def test_rgb_array_frames_from_the_top_camera_where_an_opengl_context_exists():
    """In a process of its own with MUJOCO_GL=egl (skipped where EGL gives no context): check_env's render
    check and a frame of the swimmer."""
    script = (
        "import gymnasium as gym, numpy as np, purcell_twin.envs\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "from purcell_twin.envs.render import NoOpenGL\n"
        f"env = gym.make({SWIMMER!r}, render_mode='rgb_array')\n"
        "env.reset(seed=0)\n"
        "try:\n    frame = env.render()\nexcept NoOpenGL:\n    raise SystemExit(77)\n"
        "check_env(env.unwrapped)\n"
        "print(frame.shape, frame.dtype, int((frame.std(axis=2) > 30).sum()))\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", script], env={**os.environ, "MUJOCO_GL": "egl"}, capture_output=True, text=True
    )
    if run.returncode == 77:
        pytest.skip("no OpenGL context through EGL here")
    assert run.returncode == 0, run.stderr
    shape, dtype, coloured = run.stdout.split(") ")[0] + ")", *run.stdout.split(") ")[1].split()
    assert (shape, dtype) == ("(480, 480, 3)", "uint8") and int(coloured) > 50  # the swimmer's pixels


def test_make_vec_steps_two_twins_in_sync():
    envs = gym.make_vec(SWIMMER, num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 14) and obs.dtype == np.float32
    obs, rewards, terminated, truncated, _ = envs.step(np.zeros((2, 2), dtype=np.float32))
    assert obs.shape == (2, 14) and rewards.shape == (2,) and not (terminated.any() or truncated.any())
    envs.close()


@pytest.mark.slow
def test_a_short_ars_run_improves_on_its_initial_policy(tmp_path):
    out = tmp_path / "ars"
    command = [sys.executable, str(ROOT / "examples" / "rl" / "ars.py"), "--seed", "0", "--out", str(out)]
    run = subprocess.run([*command, "--iterations", "12", "--episode-s", "6"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["eval_speed_mps"] > result["initial_eval_speed_mps"] + 0.005
    assert (out / "policy.npz").is_file() and (out / "learning_curve.png").is_file()
