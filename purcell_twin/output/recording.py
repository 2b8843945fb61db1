"""What a run logs to rerun, in bulk (``send_columns``): the MJCF's own geometry moved by the recorded
poses, the trajectory, the path, events, the error, joint and motor plots; and a default blueprint.

Entity paths (a contract for users' blueprints and scripts): ``world/swimmer/<body>[/<geom>]``,
``world/trajectory``, ``world/path``, ``world/events``, ``world/mocap``, ``plots/error/{e,estimated,threshold_*}``,
``plots/joints/<joint>/{reference,measured}``, ``plots/motors/<joint>/{voltage,current}``, ``log/events``.
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from purcell_twin.settings.params import Params
from twin.mjcf import JOINTS, Addresses, compile_model

TIMELINE = "sim_time"
BODIES = ("central_link", "float", "rear_link", "front_link")


def blueprint(centre_xy=(0.75, 0.4), span_m: float = 2.0) -> rrb.Blueprint:
    """Top-down pool view (the trajectory so far), the error plot, joint and motor plots, the event log."""
    cx, cy = centre_xy
    so_far = rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    pool = rrb.Spatial3DView(
        origin="/world",
        name="pool (top-down)",
        time_ranges=so_far,
        eye_controls=rrb.EyeControls3D(
            position=[cx, cy, 1.2 * span_m], look_target=[cx, cy, 0.0], eye_up=[0.0, 1.0, 0.0]
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            pool,
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots/error", name="cross-track error (m)"),
                rrb.TimeSeriesView(origin="/plots/joints", name="joint angles (rad)"),
                rrb.TimeSeriesView(origin="/plots/motors", name="motors (V, A)"),
                rrb.TextLogView(origin="/log/events", name="events"),
            ),
        ),
        collapse_panels=True,
    )


def _geoms(model: mujoco.MjModel, body: str):
    """The visual geoms of a body as rerun archetypes in the body's frame (boxes and meshes)."""
    out: list[tuple[str, rr.Boxes3D | rr.Mesh3D]] = []
    b = model.body(body).id
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != b or model.geom_group[g] >= 3:  # groups 3+ hold collision/fluid shapes
            continue
        name = model.geom(g).name or f"geom_{g}"
        pos, quat = model.geom_pos[g], model.geom_quat[g]  # quat w, x, y, z
        rgba = (np.clip(model.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            out.append(
                (
                    name,
                    rr.Boxes3D(
                        half_sizes=[model.geom_size[g]],
                        centers=[pos],
                        quaternions=[rr.Quaternion(xyzw=[*quat[1:], quat[0]])],
                        colors=[rgba],
                        fill_mode="solid",
                    ),
                )
            )
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            verts = model.mesh_vert[v0 : v0 + nv] @ rot.reshape(3, 3).T + pos
            out.append(
                (
                    name,
                    rr.Mesh3D(
                        vertex_positions=verts, triangle_indices=model.mesh_face[f0 : f0 + nf], albedo_factor=rgba
                    ),
                )
            )
    return out


class RunRecording:
    """Logs a run to a recording stream as its samples come in; every call sends only what is new."""

    def __init__(
        self,
        stream: rr.RecordingStream,
        params: Params,
        frame_xy: np.ndarray,
        world: str = "world",
        plots: str = "plots",
        trail_rgb=(230, 120, 30),
    ):
        """``frame_xy`` (n, 2) are the points the top-down view must show (the path, or the trajectory).
        ``world`` and ``plots`` root the entity paths (a second swimmer in the same recording, e.g. the
        analytic model next to the twin, goes under ``world/analytic`` and ``plots/analytic``)."""
        self.rec, self.params, self.world, self.plots = stream, params, world, plots
        self.model = compile_model(params)
        self.data = mujoco.MjData(self.model)
        where = Addresses(self.model)
        self.pose_qpos, self.qpos_adr = where.pose_qpos, where.joint_qpos
        self.body_ids = [self.model.body(b).id for b in BODIES]
        self.sent = 0
        self.events_sent = 0
        self.estimates_sent = 0
        self.mocap_sent = 0
        rec = self.rec
        lo, hi = np.min(frame_xy, axis=0), np.max(frame_xy, axis=0)
        rec.send_blueprint(blueprint((lo + hi) / 2, float(np.max(hi - lo)) + 0.5))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for body in BODIES:
            for name, archetype in _geoms(self.model, body):
                rec.log(f"{world}/swimmer/{body}/{name}", archetype, static=True)
        rec.log(f"{world}/trajectory", rr.Points3D.from_fields(colors=[trail_rgb], radii=[0.004]), static=True)
        for j, colour in zip(JOINTS, ([31, 119, 180], [255, 127, 14])):
            rec.log(
                f"{plots}/joints/{j}/reference",
                rr.SeriesLines(colors=[[150, 150, 150]], names=f"{j} reference"),
                static=True,
            )
            rec.log(f"{plots}/joints/{j}/measured", rr.SeriesLines(colors=[colour], names=f"{j} angle"), static=True)
            rec.log(
                f"{plots}/motors/{j}/voltage", rr.SeriesLines(colors=[colour], names=f"{j} voltage (V)"), static=True
            )
            rec.log(
                f"{plots}/motors/{j}/current",
                rr.SeriesLines(colors=[colour], widths=0.5, names=f"{j} current (A)"),
                static=True,
            )

    def path(self, points: np.ndarray, threshold_m: float | None) -> None:
        """The target path (static): its polyline and waypoints; the threshold band's styling."""
        xyz = np.c_[points, np.zeros(len(points))]
        self.rec.log("world/path", rr.LineStrips3D([xyz], colors=[[40, 160, 60]], radii=[0.003]), static=True)
        self.rec.log("world/path/waypoints", rr.Points3D(xyz, colors=[[40, 160, 60]], radii=[0.01]), static=True)
        self.rec.log("plots/error/e", rr.SeriesLines(colors=[[200, 30, 30]], names="e"), static=True)
        self.rec.log(
            "plots/error/estimated",
            rr.SeriesPoints(colors=[[30, 90, 200]], markers="circle", marker_sizes=3.0, names="e estimated"),
            static=True,
        )
        if threshold_m is not None:
            for side in ("upper", "lower"):
                self.rec.log(
                    f"plots/error/threshold_{side}",
                    rr.SeriesLines(colors=[[120, 120, 120]], names=f"threshold ({side})"),
                    static=True,
                )
        self.threshold_m = threshold_m

    def samples(self, traj, error_m: np.ndarray | None = None) -> None:
        """The recorded samples not sent yet: body poses, trajectory points, joints, motors, error."""
        new = slice(self.sent, len(traj.t))
        t = traj.t[new]
        if len(t) == 0:
            return
        time = [rr.TimeColumn(TIMELINE, duration=t)]
        positions, quaternions = self._body_poses(traj.pose[new], traj.alpha[new])
        for k, body in enumerate(BODIES):
            self.rec.send_columns(
                f"{self.world}/swimmer/{body}",
                indexes=time,
                columns=rr.Transform3D.columns(translation=positions[:, k], quaternion=quaternions[:, k]),
            )
        self.rec.send_columns(
            f"{self.world}/trajectory",
            indexes=time,
            columns=rr.Points3D.columns(positions=np.c_[traj.pose[new, :2], np.zeros(len(t))]).partition(
                np.ones(len(t), dtype=int)
            ),
        )
        for j, joint in enumerate(JOINTS):
            self._series(f"{self.plots}/joints/{joint}/reference", time, traj.alpha_ref[new, j])
            self._series(f"{self.plots}/joints/{joint}/measured", time, traj.alpha[new, j])
            if "voltage" in traj.extra:
                self._series(f"{self.plots}/motors/{joint}/voltage", time, traj.extra["voltage"][new, j])
                self._series(f"{self.plots}/motors/{joint}/current", time, traj.extra["current"][new, j])
        if error_m is not None:
            self._series("plots/error/e", time, error_m)
            if self.threshold_m is not None:
                band = np.full(len(t), self.threshold_m)
                self._series("plots/error/threshold_upper", time, band)
                self._series("plots/error/threshold_lower", time, -band)
        self.sent = len(traj.t)

    def events(self, events: list[dict]) -> None:
        """Events not sent yet: a marker where each fired (``x_m``, ``y_m``) and a text line (time, kind,
        error)."""
        for event in events[self.events_sent :]:
            self.rec.set_time(TIMELINE, duration=event["t_s"])
            self.rec.log(
                "world/events",
                rr.Points3D(
                    [[event["x_m"], event["y_m"], 0.0]], radii=[0.015], colors=[[220, 0, 120]], labels=[event["kind"]]
                ),
            )
            self.rec.log(
                "log/events",
                rr.TextLog(
                    f"t = {event['t_s']:.1f} s: {event['kind']} event, e = {event['error_m'] * 100:+.1f} cm",
                    level=rr.TextLogLevel.INFO,
                ),
            )
        self.events_sent = len(events)

    def estimates(self, beliefs: list[dict]) -> None:
        """What the follower believed at each primitive end not sent yet: its estimate of e (its
        cycle-mean position's distance to the active segment), at the time it held it."""
        new = beliefs[self.estimates_sent :]
        if new:
            time = [rr.TimeColumn(TIMELINE, duration=[b["t_s"] for b in new])]
            self._series("plots/error/estimated", time, np.array([b["error_m"] for b in new]))
        self.estimates_sent = len(beliefs)

    def mocap(self, capture) -> None:
        """Samples of a ``MotionCapture`` not sent yet that reached the controller, at their capture times."""
        new = slice(self.mocap_sent, len(capture.capture_t))
        keep = np.asarray(capture.arrived[new], dtype=bool)
        if keep.any():
            times = np.asarray(capture.capture_t[new])[keep]
            xy = np.asarray(capture.pose[new])[keep, :2]
            self.rec.send_columns(
                "world/mocap",
                indexes=[rr.TimeColumn(TIMELINE, duration=times)],
                columns=rr.Points3D.columns(positions=np.c_[xy, np.zeros(len(xy))]).partition(
                    np.ones(len(xy), dtype=int)
                ),
            )
        self.mocap_sent = len(capture.capture_t)

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()

    def _series(self, entity: str, time, values: np.ndarray) -> None:
        self.rec.send_columns(entity, indexes=time, columns=rr.Scalars.columns(scalars=values))

    def _body_poses(self, pose: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (n, bodies, 3) and quaternions xyzw (n, bodies, 4) from MuJoCo's kinematics."""
        m, d = self.model, self.data
        n = len(pose)
        pos, quat = np.empty((n, len(BODIES), 3)), np.empty((n, len(BODIES), 4))
        for i in range(n):
            d.qpos[self.pose_qpos] = pose[i]
            d.qpos[self.qpos_adr] = alpha[i]
            mujoco.mj_kinematics(m, d)
            pos[i] = d.xpos[self.body_ids]
            quat[i] = d.xquat[self.body_ids][:, [1, 2, 3, 0]]
        return pos, quat


def log_motor_tests(stream: rr.RecordingStream, series: dict) -> None:
    """The bench tests of ``purcell-twin motor``, each from its own t = 0 (overlaid, as Figure 7):
    ``plots/joints/<joint>/<test>/{reference,measured}`` and ``plots/motors/<joint>/<test>/voltage``."""
    stream.send_blueprint(
        rrb.Blueprint(
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots/joints", name="joint angles (rad)"),
                rrb.TimeSeriesView(origin="/plots/motors", name="motor voltage (V)"),
            ),
            collapse_panels=True,
        )
    )
    for key, s in series.items():
        test, joint = key.split("_")
        time = [rr.TimeColumn(TIMELINE, duration=s["t"])]
        for entity, values in (
            (f"plots/joints/{joint}/{test}/reference", s["reference"]),
            (f"plots/joints/{joint}/{test}/measured", s["angle"]),
            (f"plots/motors/{joint}/{test}/voltage", s["voltage"]),
        ):
            stream.send_columns(entity, indexes=time, columns=rr.Scalars.columns(scalars=values))
    stream.flush()
    stream.disconnect()
