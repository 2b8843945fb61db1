"""The ``purcell-twin`` command: ``params``, ``gait``, ``motor``, ``follow``, ``compare``, ``reproduce``; bad input is a one-line error."""

from __future__ import annotations

import argparse
import json
import sys
import tomllib

import numpy as np

from twin import config
from twin.errors import ConfigError, SimulationDiverged


def _parse_setting(text: str) -> tuple[str, object]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. hydro.C_D=1.2")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip(), value


def _add_param_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default=config.DEFAULT_PRESET,
                        help=f"named parameter preset (default {config.DEFAULT_PRESET})")
    parser.add_argument("--params", action="append", default=[], metavar="FILE.toml",
                        help="TOML file of parameter overrides (repeatable, applied in order)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one parameter by its dotted path, e.g. --set hydro.C_D=1.2")


def _resolve(args, extra: dict | None = None):
    dotted = dict(_parse_setting(s) for s in args.set)
    dotted.update({k: v for k, v in (extra or {}).items() if v is not None})
    return config.load(args.preset, args.params, dotted)


def cmd_params(args) -> int:
    params = _resolve(args)
    if args.format == "table":
        print(config.describe(params))
    else:
        print(config.dumps(params, args.format), end="" if args.format == "toml" else "\n")
    return 0


def cmd_gait(args) -> int:
    from controllers.gaits import gait_from_params
    from twin import figures, outputs
    from twin.runs import run_gait

    extra = {**_gait_overrides(args), "sim.regime": args.regime, "hydro.model": args.hydro}
    if args.current is not None:
        extra["fluid.current_x_mps"], extra["fluid.current_y_mps"] = args.current
    params = _resolve(args, extra)
    gait_from_params(params)
    out = outputs.prepare(args.out, args.force) if args.out else None
    stream, server = _open_viewer(args, "gait")
    summary, traj = run_gait(params, args.plant)
    _emit(summary, args.json)
    series = {"t": traj.t, "pose": traj.pose, "alpha": traj.alpha, "alpha_ref": traj.alpha_ref,
              **{k: v for k, v in traj.extra.items() if isinstance(v, np.ndarray)}}
    if stream is not None:
        from twin.recording import RunRecording

        rec = RunRecording(stream, params, frame_xy=traj.pose[:, :2])
        rec.samples(traj)
        rec.close()
    if out:
        outputs.write_run(out, params, summary, series)
        figures.trajectory(series, out / "trajectory.png", f"{params.gait.kind} gait on the {args.plant} plant")
        figures.joints(series, out / "joints.png")
    pc = summary["per_cycle"]
    mean_dx = sum(c["dx_m"] for c in pc) / max(len(pc), 1)
    print(f"{args.plant}: {len(pc)} cycles of {params.gait.kind} ({params.gait.direction}), "
          f"mean dx per cycle {mean_dx * 1000:.2f} mm, total ({summary['total']['dx_m']:.4f} m, "
          f"{summary['total']['dy_m']:.4f} m, {summary['total']['dtheta_rad']:.4f} rad), "
          f"wall {summary['wall_time_s']:.2f} s for {summary['sim_time_s']:.1f} s simulated", file=sys.stderr)
    return _finish(summary["status"], server)


def cmd_motor(args) -> int:
    from controllers.motor_tuning import run_motor
    from twin import figures, outputs

    params = _resolve(args)
    out = outputs.prepare(args.out, args.force) if args.out else None
    stream, server = _open_viewer(args, "motor")
    summary, series, tuned = run_motor(params)
    _emit(summary, args.json)
    if stream is not None:
        from twin.recording import log_motor_tests

        log_motor_tests(stream, series)
    if out:
        flat = {f"{name}_{key}": values for name, s in series.items() for key, values in s.items()}
        outputs.write_run(out, tuned, summary, flat)
        for kind in ("step", "ramp"):
            figures.motor_responses(series, kind, out / f"motor_{kind}.png")
    ident, d = summary["identification"], summary["design"]
    steps = ", ".join(f"{j} {summary['twin'][j]['step']['settling_time_s']:.3f} s / "
                      f"{summary['twin'][j]['step']['overshoot_pct']:.2f} %" for j in ("rear", "front"))
    print(f"identified K rear {ident['rear']['K_rad_s_per_v']:.4f}, front {ident['front']['K_rad_s_per_v']:.4f} "
          f"rad/s/V, tau rear {ident['rear']['tau_s'] * 1000:.1f}, front {ident['front']['tau_s'] * 1000:.1f} ms; "
          f"designed Kp {d['kp_v_per_rad']:.3f} V/rad, Kd {d['kd_v_s_per_rad']:.4f} V s/rad; "
          f"twin step settling / overshoot: {steps}", file=sys.stderr)
    return _serve_until_interrupted(server)


def cmd_follow(args) -> int:
    from controllers.follow_run import run_follow
    from twin import figures, outputs

    extra = {"follow.path": args.path, "follow.threshold_m": args.threshold, "follow.eval_every": args.eval_every,
             "follow.open_loop": True if args.open_loop else None, "mocap.rate_hz": args.mocap_rate,
             "mocap.delay_s": args.mocap_delay, "mocap.noise_m": args.mocap_noise, "mocap.loss": args.mocap_loss,
             "hydro.model": args.hydro}
    params = _resolve(args, extra)
    out = outputs.prepare(args.out, args.force) if args.out else None
    stream, server = _open_viewer(args, f"follow-{params.follow.path}")
    summary, series = run_follow(params, args.plant, args.seed, stream=stream, progress=True)
    _emit(summary, args.json)
    if out:
        outputs.write_run(out, params, summary, series)
        label = f"{params.follow.path} on the {args.plant} plant"
        figures.trajectory(series, out / "trajectory.png", label)
        threshold = None if params.follow.open_loop else params.follow.threshold_m
        figures.error_band(series, threshold, out / "error.png", f"cross-track error, {label}")
        figures.joints(series, out / "joints.png")
    mode = "open loop" if params.follow.open_loop else f"threshold {params.follow.threshold_m:g} m"
    print(f"{args.plant}: path {params.follow.path}, {mode}: "
          f"{'reached the end' if summary['reached_end'] else 'did NOT reach the end'} in "
          f"{summary['sim_time_s']:.0f} s; MSE {summary['mse_m2'] * 1e4:.1f} cm^2, max |e| "
          f"{summary['max_abs_error_m'] * 100:.1f} cm; {len(summary['events'])} events, "
          f"{summary['n_translation_primitives']} translation and {summary['n_rotation_primitives']} rotation "
          f"primitives; wall {summary['wall_time_s']:.1f} s", file=sys.stderr)
    return _finish(summary["status"], server)


def _finish(status: str, server) -> int:
    """Exit code of a run that may have been interrupted (130) or diverged (3); its outputs are written."""
    if status == "completed":
        return _serve_until_interrupted(server)
    if server:
        server.stop()
    if status == "interrupted":
        print("purcell-twin: interrupted; the outputs hold the run up to then", file=sys.stderr)
        return 130
    print(f"purcell-twin: simulation {status} (the outputs hold the run up to then)", file=sys.stderr)
    return 3


def cmd_compare(args) -> int:
    from twin import figures, outputs
    from twin.compare import compare
    from twin.trajectory import per_cycle

    extra = {**_gait_overrides(args), "hydro.model": args.hydro, "hydro.added_mass_form": args.form}
    params = _resolve(args, extra)
    out = outputs.prepare(args.out, args.force) if args.out else None
    stream, server = _open_viewer(args, f"compare-{args.mode}")
    summary, twin, analytic = compare(params, args.mode)
    _emit(summary, args.json)
    if stream is not None:
        from twin.recording import RunRecording

        both = np.concatenate([twin.pose[:, :2], analytic.pose[:, :2]])
        RunRecording(stream, params, both).samples(twin)
        analytic_rec = RunRecording(stream, params, both, world="world/analytic", plots="plots/analytic",
                                    trail_rgb=(31, 119, 180))
        analytic_rec.samples(analytic)
        analytic_rec.close()
    if out:
        n = min(len(twin.t), len(analytic.t))
        series = {"t": twin.t[:n], "twin_pose": twin.pose[:n], "analytic_pose": analytic.pose[:n],
                  "twin_alpha": twin.alpha[:n], "twin_alpha_ref": twin.alpha_ref[:n], "analytic_alpha": analytic.alpha[:n]}
        outputs.write_run(out, params, summary, series)
        figures.comparison(twin, analytic, per_cycle(twin), per_cycle(analytic), out / "comparison.png",
                           f"{args.mode}: twin {params.hydro.model} vs analytic ({params.hydro.added_mass_form})")
    print(f"compare ({args.mode}, twin {params.hydro.model}, analytic {params.hydro.added_mass_form}): "
          f"net displacement per cycle differs by {100 * summary['rel_diff_displacement']:.2f} % on average; "
          f"central links {1000 * summary['rms_distance_m']:.2f} mm apart (RMS), "
          f"{1000 * summary['max_distance_m']:.2f} mm at most", file=sys.stderr)
    return _serve_until_interrupted(server)


def cmd_reproduce(args) -> int:
    from twin import outputs
    from twin.reproduce import Setting, reproduce

    params = _resolve(args)
    out = outputs.prepare(args.out, args.force)
    (out / "params.toml").write_text(config.dumps(params, "toml"))
    report = reproduce(params, out, Setting.quick() if args.quick else Setting(), args.workers)
    print(f"purcell-twin: report written to {report}", file=sys.stderr)
    return 0


def _open_viewer(args, recording_id: str):
    from twin.viewer import ViewerOptions, open_stream

    options = ViewerOptions(rrd=args.rrd, spawn=args.spawn, serve=args.serve, bind=args.bind)
    stream, server = open_stream(options, recording_id)
    if server is not None:
        print(f"purcell-twin: web viewer at {server.url}", file=sys.stderr)
    return stream, server


def _serve_until_interrupted(server) -> int:
    """With --serve, keep the web viewer up after the run until Ctrl-C."""
    if server is None:
        return 0
    print(f"purcell-twin: serving the recording at {server.url} (Ctrl-C to stop)", file=sys.stderr)
    try:
        server.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


def _emit(summary: dict, path: str | None) -> None:
    from twin.outputs import write_json

    if path == "-":
        print(json.dumps(summary, indent=2))
    elif path:
        write_json(path, summary)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="purcell-twin", description="A digital twin of a motor-driven Purcell "
                                     "three-link swimmer: gaits, motors, path following, twin against model.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("params", help="print the fully resolved parameter set")
    _add_param_args(p)
    p.add_argument("--format", choices=("toml", "json", "table"), default="toml",
                   help="toml or json (loadable with --params), or a table with units and provenance")
    p.set_defaults(func=cmd_params)

    g = sub.add_parser("gait", help="run whole cycles of a gait, open loop, on either plant")
    _add_param_args(g)
    g.add_argument("--plant", choices=("analytic", "twin"), default="analytic")
    g.add_argument("--regime", choices=("inertial", "stokes"), help="analytic model regime")
    g.add_argument("--hydro", choices=("morison", "native_complete", "native"), help="twin fluid model")
    _add_gait_args(g)
    g.add_argument("--current", type=float, nargs=2, metavar=("VX", "VY"), help="uniform current, m/s")
    _add_run_args(g)
    g.set_defaults(func=cmd_gait)

    m = sub.add_parser("motor", help="identify both motors on the twin, design the PD, measure step and ramp")
    _add_param_args(m)
    _add_run_args(m)
    m.set_defaults(func=cmd_motor)

    c = sub.add_parser("compare", help="the same gait on the twin and on the analytic model, with the differences")
    _add_param_args(c)
    c.add_argument("--mode", choices=("replay", "reference"), default="replay",
                   help="replay: the analytic model moves its joints as the twin's did; reference: both from the gait")
    c.add_argument("--hydro", choices=("morison", "native_complete", "native"), help="twin fluid model")
    c.add_argument("--form", choices=("kirchhoff", "inertial", "kelasidi"), help="added-mass form of both")
    _add_gait_args(c)
    _add_run_args(c)
    c.set_defaults(func=cmd_compare)

    r = sub.add_parser("reproduce", help="regenerate the analogues of the paper's results into DIR/report.md")
    _add_param_args(r)
    r.add_argument("--out", metavar="DIR", required=True, help="folder for report.md, figures, tables, recordings")
    r.add_argument("--force", action="store_true", help="overwrite an existing --out folder")
    r.add_argument("--quick", action="store_true", help="a reduced study (few cycles, short paths), for tests")
    r.add_argument("--workers", type=int, metavar="N", help="worker processes (default: one per core)")
    r.set_defaults(func=cmd_reproduce)

    f = sub.add_parser("follow", help="follow a path with the event-triggered controller (or open loop)")
    _add_param_args(f)
    f.add_argument("--plant", choices=("twin", "analytic"), default="twin")
    f.add_argument("--hydro", choices=("morison", "native_complete", "native"), help="twin fluid model")
    f.add_argument("--path", metavar="straight|inclined|combined|FILE",
                   help="a scenario, or a .csv/.toml file of waypoints (default: follow.path)")
    f.add_argument("--threshold", type=float, metavar="M", help="event threshold e_th, m")
    f.add_argument("--eval-every", type=int, metavar="N", help="evaluate the trigger every N primitives")
    f.add_argument("--open-loop", action="store_true", help="translation only, after the initial alignment")
    f.add_argument("--mocap-rate", type=float, metavar="HZ", help="motion-capture rate")
    f.add_argument("--mocap-delay", type=float, metavar="S", help="latency from capture to the controller")
    f.add_argument("--mocap-noise", type=float, metavar="M", help="standard deviation of the position noise")
    f.add_argument("--mocap-loss", type=float, metavar="P", help="probability that a sample is lost")
    f.add_argument("--seed", type=int, default=0, help="seed of the motion-capture noise and losses")
    _add_run_args(f)
    f.set_defaults(func=cmd_follow)
    return parser


def _add_gait_args(parser: argparse.ArgumentParser) -> None:
    """The gait options of ``gait`` and ``compare`` (each overrides its ``gait.*`` parameter)."""
    parser.add_argument("--gait", choices=("square", "bisquare", "circle", "polygon"))
    parser.add_argument("--corners", help="polygon corners 'a1,a2;a1,a2;...' in rad")
    parser.add_argument("--direction", choices=("cw", "ccw"))
    parser.add_argument("--amplitude", type=float, metavar="RAD")
    parser.add_argument("--period", type=float, metavar="S")
    parser.add_argument("--cycles", type=int, metavar="N")


def _gait_overrides(args) -> dict:
    """The dotted ``gait.*`` overrides of the options added by :func:`_add_gait_args`."""
    from controllers.gaits import parse_corners

    extra = {"gait.kind": args.gait, "gait.direction": args.direction, "gait.amplitude_rad": args.amplitude,
             "gait.period_s": args.period, "gait.cycles": args.cycles}
    if args.corners is not None:
        extra["gait.corners"] = parse_corners(args.corners)
    return extra


def _add_run_args(parser: argparse.ArgumentParser) -> None:
    """The summary, run outputs and rerun viewing, shared by every command that simulates."""
    parser.add_argument("--json", metavar="PATH", help="write the JSON summary here ('-' for stdout)")
    parser.add_argument("--out", metavar="DIR", help="write params.toml, summary.json, series.npz and figures")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out folder")
    view = parser.add_argument_group("rerun (headless unless one of these is given)")
    view.add_argument("--rrd", metavar="PATH", help="save the rerun recording to this .rrd file")
    view.add_argument("--spawn", action="store_true", help="stream to a native rerun viewer (needs a display)")
    view.add_argument("--serve", action="store_true", help="serve a web viewer and print its URL; after the "
                      "run it keeps serving until Ctrl-C")
    view.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                      help="address the web viewer listens on (default 127.0.0.1: this machine only)")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"purcell-twin: error: {exc}", file=sys.stderr)
        return 2
    except SimulationDiverged as exc:
        print(f"purcell-twin: simulation diverged: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("purcell-twin: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
