"""One path-following run as a pure function of its resolved parameters (plant and seed included): JSON
summary and time series.
A recording stream and a progress bar may watch it; neither changes the result."""

from __future__ import annotations

import dataclasses
import time
from typing import TypedDict

import numpy as np
from tqdm import tqdm

from controllers.follower import EvaluationRecord, EventRecord, EventTriggeredFollower, FollowLog
from controllers.path import Path, load_path
from controllers.primitives import ROTATION_PREFIX, STEERING_PREFIX, Primitive, characterisation_time_s
from purcell_twin.runs.characterisation import library
from purcell_twin.runs.follow_score import NO_SCORE, Score, alignment_end_s, measure_truth, score, true_errors
from purcell_twin.runs.gait_runs import make_plant
from purcell_twin.runs.plants import plant_kind
from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.errors import SimulationDiverged, stop_status
from twin.mocap import MotionCapture
from twin.stop import StopToken
from twin.trajectory import Trajectory


def still_water(params: Params) -> Params:
    """``params`` with the current off: the water the primitives are characterised in."""
    return config.apply(params, dotted={"fluid.current_x_mps": 0.0, "fluid.current_y_mps": 0.0})


def still_water_plant(params: Params, plant, stop: StopToken | None = None):
    """The plant the primitives are characterised on: in still water, as in a tank before the flow is on
    (a current is a disturbance the follower measures, not part of the primitives); ``plant`` itself when
    there is no current."""
    if params.fluid.current_x_mps == params.fluid.current_y_mps == 0.0:
        return plant
    return make_plant(still_water(params), params.follow.plant, stop)


def characterisation_key(params: Params) -> tuple:
    """What a run's library depends on: every parameter but the follower's and the motion capture's, in still water,
    and the follower's plant, amplitude, period, correction and turn loops."""
    f = params.follow
    still = still_water(params)
    plant = tuple(getattr(still, s.name) for s in dataclasses.fields(still) if s.name not in ("follow", "mocap"))
    gaits = (f.amplitude_rad, f.primitive_period_s, f.correction, f.turn_left_fourier, f.turn_right_fourier)
    return plant, f.plant, gaits


_last_library: tuple[tuple, dict[str, Primitive]] | None = None  # the key and the library last characterised


def forget_library() -> None:
    """Drop the kept library (:func:`follower_library`): the next run characterises anew, as in a new process."""
    global _last_library
    _last_library = None


def follower_library(params: Params, plant, stop: StopToken | None = None) -> dict[str, Primitive]:
    """The run's library (purcell_twin.runs.characterisation.library), characterised on ``plant`` or, in a current,
    a still-water plant of its kind. It depends only on :func:`characterisation_key`, not on the path, the current
    or the motion capture, so the last one is kept and reused by the next run of the process that has the same key
    (the runs of a sweep, say; steering's takes about 2.5 s on the twin)."""
    global _last_library
    key = characterisation_key(params)
    if _last_library is None or _last_library[0] != key:
        f = params.follow
        loops = (f.turn_left_fourier, f.turn_right_fourier)
        water = still_water_plant(params, plant, stop)
        _last_library = key, library(water, f.amplitude_rad, f.primitive_period_s, f.correction, loops)
    return dict(_last_library[1])


def at_rest(pose) -> Trajectory:
    """The one sample of a run stopped before its plant was built: the swimmer at its start."""
    return Trajectory(
        t=np.zeros(1),
        pose=np.array([pose], dtype=float),
        velocity=np.zeros((1, 3)),
        alpha=np.zeros((1, 2)),
        alpha_ref=np.zeros((1, 2)),
        cycle_period_s=0.0,
        cycles=0,
        wall_time_s=0.0,
    )


class _Watcher:
    """Called by the follower after each primitive: the progress bar (m along the path); and, at most once
    per ``flush_s`` of wall time (and at the end), the new samples to the recording, in bulk."""

    def __init__(self, path: Path, recording, show_progress: bool, flush_s: float = 1.0):
        self.recording, self.flush_s = recording, flush_s
        self.last_flush = time.perf_counter()
        total = float(np.sum([path.length(i) for i in range(path.n_segments)]))
        self.bar = tqdm(
            total=round(total, 2),
            unit="m",
            desc="path",
            delay=2.0,
            leave=False,
            disable=None if show_progress else True,
            bar_format="{desc} {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} m [{elapsed}]",
        )

    def __call__(self, follower: EventTriggeredFollower | None, plant, final: bool = False) -> None:
        """``follower`` is None while the primitives are characterised (samples only, no error)."""
        if follower is not None:
            self.bar.update(round(follower.progress_m(), 2) - self.bar.n)
        if self.recording is not None and (final or time.perf_counter() - self.last_flush >= self.flush_s):
            self.last_flush = time.perf_counter()
            traj = plant.trajectory()
            if follower is None:
                self.recording.samples(traj)
                return
            start = self.recording.sent
            error, _ = true_errors(follower.path, follower.log, traj.t[start:], traj.pose[start:])
            self.recording.samples(traj, error)
            self.recording.events(follower.log.events)
            self.recording.estimates(follower.log.estimates)
            self.recording.mocap(follower.mocap)

    def close(self) -> None:
        self.bar.close()


class HydroModel(TypedDict, total=False):
    """The twin's hydro model (the analytic plant has none to name)."""

    hydro_model: str


class FollowSummary(Score, HydroModel):
    """The JSON summary of ``follow``: its status (and the stage a stop came in), the settings, the figures on
    the truth (:class:`Score`), what the controller did and believed, and the resolved parameters."""

    status: str
    stopped_in: str | None
    plant: str
    path: dict
    threshold_m: float
    eval_every: int
    open_loop: bool
    seed: int
    events: list[EventRecord]
    evaluations: list[EvaluationRecord]
    correction: str
    n_translation_primitives: int
    n_rotation_primitives: int
    n_steering_primitives: int
    n_correction_episodes: int
    reached_end: bool
    final_pose: list[float]
    distance_to_end_m: float | None
    primitives: dict[str, dict]
    mocap: dict
    sim_time_s: float
    characterisation_sim_time_s: float
    wall_time_s: float
    params: dict


def correction_episodes(names: list[str]) -> int:
    """The corrections of a run as the paper counts its "rotations": each unbroken run of rotation primitives
    between translations (an event's correction, with as many primitives as it took, or the initial
    alignment), from the primitives' names in order."""
    rotating = [name.startswith(ROTATION_PREFIX) for name in names]
    return sum(1 for k, turning in enumerate(rotating) if turning and (k == 0 or not rotating[k - 1]))


def run_follow(
    params: Params, stream=None, progress: bool = False, stop: StopToken | None = None
) -> tuple[FollowSummary, dict]:
    """Characterise the primitives on the plant (``follow.plant``) in still water, follow ``follow.path`` from its start
    (heading along world x, as the swimmer is put in the pool), and score the run on the true trajectory.
    A run stopped by Ctrl-C, SIGTERM or a divergence, in the characterisation or on the path, is summarised
    up to then (``status``, ``stopped_in``); one that makes no progress ends early as ``stalled``."""
    f = params.follow
    path = load_path(f)
    start_clock = time.perf_counter()
    mocap = MotionCapture(params.mocap)
    recording = None
    watcher = _Watcher(path, recording, progress)
    plant, follower, primitives, status = None, None, {}, "completed"
    stage: str | None = "setup"
    try:
        plant = make_plant(params, f.plant, stop)
        mocap = MotionCapture(params.mocap, truth=plant.trajectory)  # the controller's view of the plant
        stage = "characterisation"
        if stream is not None:
            from purcell_twin.output.recording import RunRecording  # rerun and its blueprints load only when recording

            recording = watcher.recording = RunRecording(stream, params, frame_xy=path.points)
            recording.path(path.points, None if f.open_loop else f.threshold_m)
        primitives = follower_library(params, plant, stop)
        stage = "path"
        follower = EventTriggeredFollower(f, path, primitives, mocap, observer=watcher)
        follower.run(plant, (*path.points[0], 0.0))
        stage = None
    except (KeyboardInterrupt, SimulationDiverged) as exc:
        status = stop_status(exc)
    finally:
        watcher.close()
    if recording is not None and plant is not None:
        watcher(follower, plant, final=True)  # everything not sent yet, also of an interrupted primitive
        recording.close()
    log = follower.log if follower is not None else FollowLog()
    if log.stalled and status == "completed":
        status = "stalled"
    traj = plant.trajectory() if plant is not None else at_rest((*path.points[0], 0.0))
    wall = time.perf_counter() - start_clock
    if follower is not None:
        truth = measure_truth(path, log, traj.t, traj.pose)
        error, segment, mean_error = truth.error, truth.segment, truth.mean_error
        first = alignment_end_s(log, traj.t, f.correction == "steer")
        figures = score(path, log, traj.t, truth, f.threshold_m, follower.window_s(), first)
    else:  # the samples are of a characterisation run, not on the path
        error, segment = np.full(len(traj.t), np.nan), np.zeros(len(traj.t), dtype=int)
        mean_error, figures = error, NO_SCORE
    names = [p["name"] for p in log.primitives]
    model: HydroModel = {"hydro_model": params.hydro.model} if plant_kind(f.plant).hydro else {}
    summary: FollowSummary = {
        "status": status,
        "stopped_in": stage,
        "plant": f.plant,
        **model,
        "path": {"spec": f.path, **path.as_dict()},
        "threshold_m": f.threshold_m,
        "eval_every": f.eval_every,
        "open_loop": f.open_loop,
        "seed": params.mocap.seed,
        **figures,
        "events": log.events,
        "evaluations": log.evaluations,
        "correction": f.correction,
        "n_translation_primitives": names.count("translate"),
        "n_rotation_primitives": sum(1 for n in names if n.startswith(ROTATION_PREFIX)),
        "n_steering_primitives": sum(1 for n in names if n.startswith(STEERING_PREFIX)),
        "n_correction_episodes": correction_episodes(names),
        "reached_end": log.reached_end,
        "final_pose": traj.pose[-1].tolist(),
        "distance_to_end_m": path.distance_to_end(traj.pose[-1, :2]) if follower is not None else None,
        "primitives": {name: p.summary() for name, p in primitives.items()},
        "mocap": {
            "rate_hz": params.mocap.rate_hz,
            "delay_s": params.mocap.delay_s,
            "noise_m": params.mocap.noise_m,
            "noise_rad": params.mocap.noise_rad,
            "loss": params.mocap.loss,
            **mocap.statistics(),
        },
        "sim_time_s": float(traj.t[-1]) if follower is not None else 0.0,
        "characterisation_sim_time_s": characterisation_time_s(f.amplitude_rad, f.primitive_period_s, f.correction),
        "wall_time_s": wall,
        "params": config.to_dict(params),
    }
    series = {
        "t": traj.t,
        "pose": traj.pose,
        "alpha": traj.alpha,
        "alpha_ref": traj.alpha_ref,
        "error_m": error,
        "error_cycle_mean_m": mean_error,
        "segment": segment,
        "estimate_t": np.array([b["t_s"] for b in log.estimates]),
        "estimate_pose": np.array([b["pose"] for b in log.estimates]).reshape(-1, 3),
        "estimate_error_m": np.array([b["error_m"] for b in log.estimates]),
        "mocap_t": np.asarray(mocap.capture_t),
        "mocap_pose": np.asarray(mocap.pose).reshape(-1, 3),
        "mocap_arrived": np.asarray(mocap.arrived, dtype=bool),
        "event_t": np.array([e["t_s"] for e in log.events]),
        "event_kind": np.array([e["kind"] for e in log.events], dtype=str),
        "event_error_m": np.array([e["error_m"] for e in log.events]),
        "event_xy": np.array([[e["x_m"], e["y_m"]] for e in log.events]).reshape(-1, 2),
        "primitive_start_t": np.array([p["t_start_s"] for p in log.primitives]),
        "primitive_name": np.array(names, dtype=str),
        "path_points": path.points,
    }
    series.update({k: v for k, v in traj.extra.items() if isinstance(v, np.ndarray)})
    return summary, series
