"""The ``purcell-twin`` command (params, gait, motor, follow, compare, reproduce, sweep, calibrate); bad input is
one line."""

# Each command imports what it runs inside its own function (marked "# lazy"): mujoco, rerun, scipy and
# matplotlib load only for the command that needs them, so --help, --version and bad input answer at once.

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import os
import sys
import time
import tomllib
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from purcell_twin.output import outputs
from purcell_twin.runs import commands
from purcell_twin.settings import config
from twin import stop
from twin.errors import ConfigError, SimulationDiverged, stop_status

if TYPE_CHECKING:
    from twin.trajectory import Steady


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
    parser.add_argument(
        "--preset", default=config.DEFAULT_PRESET, help=f"named parameter preset: {', '.join(config.preset_names())}"
    )
    parser.add_argument(
        "--params",
        action="append",
        default=[],
        metavar="FILE",
        help="TOML (or .json) file of parameter overrides, e.g. a run folder's params.toml "
        "(repeatable, applied in order; - reads TOML from standard input)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one parameter by its dotted path, e.g. --set hydro.C_D=1.2",
    )


def _resolve(args, extra: dict | None = None):
    """The parameters: preset, --params files, --set, then every option given that sets a parameter."""
    dotted = dict(_parse_setting(s) for s in args.set)
    if args.command in commands.COMMANDS:
        for path in dotted:
            section = path.partition(".")[0]
            _refuse_unless(
                section not in commands.COMMANDS[args.command].unread,
                f"--set {path}",
                f"{args.command} does not read the {section}.* parameters",
            )
    given = {path: getattr(args, dest) for dest, path in getattr(args, "param_options", {}).items()}
    dotted.update({k: v for k, v in {**given, **(extra or {})}.items() if v is not None})
    return config.load(args.preset, args.params, dotted)


def cmd_params(args) -> int:
    params = _resolve(args)
    if args.format == "table":
        print(config.describe(params))
    else:
        print(config.dumps(params, args.format), end="" if args.format == "toml" else "\n")
    return 0


def _refuse_unless(applies: bool, option: str, why: str) -> None:
    """An option given where it does not apply is refused, not ignored."""
    if not applies:
        raise ConfigError(f"{option} does not apply here: {why}")


@dataclasses.dataclass(frozen=True)
class _Outputs:
    """Where a run writes, each checked before it starts: the --out folder, the --json and --rrd files."""

    folder: outputs.RunFolder | None
    json: outputs.OutputFile | None
    rrd: outputs.OutputFile | None


def _prepare_outputs(args) -> _Outputs:
    """Check every output path of a run (and the viewer's address and display) before it starts."""
    outputs.refuse_collisions(args.out, {"--json": args.json, "--rrd": args.rrd})
    _refuse_unless(args.serve or args.bind == DEFAULT_BIND, "--bind", "it is the address of --serve's web viewer")
    if args.force and args.out is None:
        raise ConfigError("--force does not apply here: it replaces a previous run's outputs in --out DIR")
    if args.serve:
        from purcell_twin.output.viewer import check_bind  # lazy: rerun

        check_bind(args.bind)
    if args.spawn:
        from purcell_twin.output.viewer import check_spawn  # lazy

        check_spawn()
    json_file = None if args.json in (None, "-") else outputs.prepare_file(args.json, "--json", args.command_line)
    rrd = None if args.rrd is None else outputs.prepare_file(args.rrd, "--rrd", args.command_line)
    plan = None if args.out is None else outputs.plan_folder(args.out, args.force)
    for loose in (json_file, rrd):  # every path checked: only now is anything made or removed
        if loose is not None:
            loose.create()
    return _Outputs(None if plan is None else plan.apply(args.command_line), json_file, rrd)


@contextlib.contextmanager
def _viewer(args, name: str, files: _Outputs):
    """The recording stream and web server a run asked for; however the run ends, the stream is flushed and
    closed, its .rrd file entered in its folder's manifest, and the server stopped."""
    from purcell_twin.output.viewer import ViewerOptions, open_stream  # lazy

    rrd = None if files.rrd is None else str(files.rrd.partial)  # the recording grows there, then is moved
    options = ViewerOptions(rrd=rrd, spawn=args.spawn, serve=args.serve, bind=args.bind)
    if not options.headless:
        import purcell_twin.output.recording  # noqa: F401  (mujoco and rerun load now, not in the middle of the run)
    stream = server = None
    try:
        stream, server = open_stream(options, name)
        if server is not None:
            print(f"purcell-twin: web viewer at {server.url}", file=sys.stderr)
        yield stream, server
    finally:
        try:
            if stream is not None:
                stream.flush()
                stream.disconnect()
            if files.rrd is not None:
                files.rrd.finish()
        finally:
            if server is not None:
                server.stop()


def _say(args, line: str) -> None:
    """The human result line: on stdout, unless stdout carries the JSON summary (then on stderr)."""
    print(line, file=sys.stderr if args.json == "-" else sys.stdout)


def cmd_gait(args) -> int:
    from controllers.gaits import gait_from_params  # lazy
    from purcell_twin.runs.gait_runs import check_gait_period, check_record_fits  # lazy
    from purcell_twin.runs.plants import plant_kind  # lazy: mujoco

    extra = {}
    if args.current is not None:
        extra["fluid.current_x_mps"], extra["fluid.current_y_mps"] = args.current
    params = _resolve_gait(args, extra)
    plant = params.gait.plant
    kind = plant_kind(plant)
    _refuse_unless(
        args.regime is None or kind.regime, "--regime", f"it chooses the analytic model, and the plant is {plant}"
    )
    _refuse_unless(
        args.hydro is None or kind.hydro, "--hydro", f"it chooses the twin's fluid model, and the plant is {plant}"
    )
    kind.check(params)
    check_gait_period(params)
    gait_from_params(params)
    check_record_fits(
        "gait.cycles", params.gait.cycles, params.gait.cycles * params.gait.period_s, params.sim.sample_rate_hz
    )
    files = _prepare_outputs(args)
    out = files.folder
    with _viewer(args, "gait", files) as (stream, server):
        summary, traj = commands.run("gait", params, stop=args.stop)
        series = {
            "t": traj.t,
            "pose": traj.pose,
            "alpha": traj.alpha,
            "alpha_ref": traj.alpha_ref,
            **{k: v for k, v in traj.extra.items() if isinstance(v, np.ndarray)},
        }
        _emit(summary, args.json, files)
        if out:
            from purcell_twin.output import figures  # lazy: matplotlib, for --out only

            out.write_run(params, summary, series)
            title = f"{params.gait.kind} gait on the {plant} plant"
            out.record(figures.trajectory(series, out.file("trajectory.png"), title))
            out.record(figures.joints(series, out.file("joints.png"), params.gait.period_s))
        if stream is not None:
            from purcell_twin.output.recording import RunRecording  # lazy

            rec = RunRecording(stream, params, frame_xy=traj.pose[:, :2])
            rec.samples(traj)
            rec.close()
        _say(
            args,
            f"{plant}: {len(summary['per_cycle'])} cycles of {params.gait.kind} ({params.gait.direction}), "
            f"{_steady_line(summary['steady'], summary['steady_reason'])}, total ({summary['total']['dx_m']:.4f} m, "
            f"{summary['total']['dy_m']:.4f} m, {summary['total']['dtheta_rad']:.4f} rad), "
            f"wall {summary['wall_time_s']:.2f} s for {summary['sim_time_s']:.1f} s simulated",
        )
        return _finish(summary["status"], server, args.stop)


def cmd_motor(args) -> int:
    params = _resolve(args)
    files = _prepare_outputs(args)
    out = files.folder
    with _viewer(args, "motor", files) as (stream, server):
        summary, (series, tuned) = commands.run("motor", params, stop=args.stop)
        _emit(summary, args.json, files)
        if out:
            from purcell_twin.output import figures  # lazy: matplotlib, for --out only

            flat = {f"{name}_{key}": values for name, s in series.items() for key, values in s.items()}
            out.write_run(tuned, summary, flat)
            for kind in ("step", "ramp"):
                out.record(figures.motor_responses(series, kind, out.file(f"motor_{kind}.png")))
        if stream is not None:
            from purcell_twin.output.recording import log_motor_tests  # lazy

            log_motor_tests(stream, series)
        ident, d = summary["identification"], summary["design"]
        steps = ", ".join(
            f"{j} {summary['twin'][j]['step']['settling_time_s']:.3f} s / "
            f"{summary['twin'][j]['step']['overshoot_pct']:.2f} %"
            for j in ("rear", "front")
        )
        _say(
            args,
            f"identified K rear {ident['rear']['K_rad_s_per_v']:.4f}, front "
            f"{ident['front']['K_rad_s_per_v']:.4f} rad/s/V, tau rear {ident['rear']['tau_s'] * 1000:.1f}, front "
            f"{ident['front']['tau_s'] * 1000:.1f} ms; designed Kp {d['kp_v_per_rad']:.3f} V/rad, Kd "
            f"{d['kd_v_s_per_rad']:.4f} V s/rad; twin step settling / overshoot: {steps}",
        )
        return _serve_until_interrupted(server, args.stop)


def cmd_follow(args) -> int:
    from controllers.primitives import characterisation_time_s  # lazy
    from purcell_twin.runs.gait_runs import check_record_fits  # lazy
    from purcell_twin.runs.plants import plant_kind  # lazy: mujoco

    params = _resolve(args)
    f = params.follow
    kind = plant_kind(f.plant)
    _refuse_unless(
        args.hydro is None or kind.hydro, "--hydro", f"it chooses the twin's fluid model, and the plant is {f.plant}"
    )
    _refuse_unless(args.threshold is None or not f.open_loop, "--threshold", "an open-loop run fires no events")
    _refuse_unless(args.correction is None or not f.open_loop, "--correction", "an open-loop run corrects nothing")
    kind.check(params)
    characterisation_s = characterisation_time_s(f.amplitude_rad, f.primitive_period_s, f.correction)
    check_record_fits(
        "follow.time_limit_s", f.time_limit_s, f.time_limit_s + characterisation_s, params.sim.sample_rate_hz
    )
    files = _prepare_outputs(args)
    out = files.folder
    with _viewer(args, f"follow-{f.path}", files) as (stream, server):
        summary, series = commands.run("follow", params, stream=stream, progress=True, stop=args.stop)
        _emit(summary, args.json, files)
        if out:
            from purcell_twin.output import figures  # lazy: matplotlib, for --out only

            out.write_run(params, summary, series)
            label = f"{f.path} on the {f.plant} plant"
            out.record(figures.trajectory(series, out.file("trajectory.png"), label))
            if summary["mse_m2"] is not None:
                band = None if f.open_loop else f.threshold_m
                out.record(figures.error_band(series, band, out.file("error.png"), f"cross-track error, {label}"))
            out.record(figures.joints(series, out.file("joints.png"), f.primitive_period_s))
        mode = "open loop" if f.open_loop else f"threshold {f.threshold_m:g} m, {f.correction}"
        if summary["mse_m2"] is None:
            _say(args, f"{f.plant}: stopped in the {summary['stopped_in']}, before the path")
        else:
            outcome = (
                "reached the end"
                if summary["reached_end"]
                else f"stalled {summary['distance_to_end_m']:.2f} m from the end"
                if summary["status"] == "stalled"
                else f"did NOT reach the end ({summary['distance_to_end_m']:.2f} m from it)"
            )

            def scaled(value: float | None, scale: float, digits: int = 1) -> str:
                """A figure of the score (a number here: the run reached the path)."""
                return f"{float(value or 0.0) * scale:.{digits}f}"

            _say(
                args,
                f"{f.plant}: path {f.path}, {mode}: {outcome} in {summary['sim_time_s']:.0f} s; MSE "
                f"{scaled(summary['mse_m2'], 1e4)} cm^2 (cycle mean {scaled(summary['mse_cycle_mean_m2'], 1e4)}), "
                f"max |e| {scaled(summary['max_abs_error_m'], 100)} cm (cycle mean "
                f"{scaled(summary['max_abs_cycle_mean_error_m'], 100)}), in the band "
                f"{scaled(summary['in_band_fraction'], 100, 0)} % of the time; events "
                + ", ".join(f"{n} {kind}" for kind, n in (summary["events_by_kind"] or {}).items())
                + f"; {_primitive_counts(summary, f.correction == 'steer')}; wall {summary['wall_time_s']:.1f} s",
            )
        return _finish(summary["status"], server, args.stop)


def _primitive_counts(summary, steering: bool) -> str:
    """How many primitives of each kind a follow run ran: translation (and steering) and rotation."""
    kinds = [f"{summary['n_translation_primitives']} translation"]
    kinds += [f"{summary['n_steering_primitives']} steering"] if steering else []
    return f"{', '.join(kinds)} and {summary['n_rotation_primitives']} rotation primitives"


EXIT_CODES = {"interrupted": 130, "terminated": 143}


def _finish(status: str, server, token: stop.StopToken) -> int:
    """Exit code of a run that may have been stopped (130 Ctrl-C, 143 SIGTERM) or diverged (3); its
    outputs are written. A completed or stalled run serves its recording on with --serve."""
    if status in ("completed", "stalled"):
        return _serve_until_interrupted(server, token)
    if status in EXIT_CODES:
        print(f"purcell-twin: {status}; the outputs hold the run up to then", file=sys.stderr)
        return EXIT_CODES[status]
    print(f"purcell-twin: simulation {status} (the outputs hold the run up to then)", file=sys.stderr)
    return 3


def cmd_compare(args) -> int:
    from purcell_twin.runs.gait_runs import check_record_fits  # lazy
    from twin.trajectory import per_cycle  # lazy
    from twin.twin_plant import check_regime  # lazy: mujoco

    params = _resolve_gait(args)
    check_regime(params)
    check_record_fits("gait.cycles", params.gait.cycles, params.gait.cycles * params.gait.period_s, params.pd.rate_hz)
    files = _prepare_outputs(args)
    out = files.folder
    with _viewer(args, f"compare-{args.mode}", files) as (stream, server):
        summary, (twin, analytic) = commands.run("compare", params, mode=args.mode, stop=args.stop)
        _emit(summary, args.json, files)
        if out:
            from purcell_twin.output import figures  # lazy: matplotlib, for --out only

            n = min(len(twin.t), len(analytic.t))
            series = {
                "t": twin.t[:n],
                "twin_pose": twin.pose[:n],
                "analytic_pose": analytic.pose[:n],
                "twin_alpha": twin.alpha[:n],
                "twin_alpha_ref": twin.alpha_ref[:n],
                "analytic_alpha": analytic.alpha[:n],
            }
            out.write_run(params, summary, series)
            figure = figures.comparison(
                twin,
                analytic,
                per_cycle(twin),
                per_cycle(analytic),
                out.file("comparison.png"),
                f"{args.mode}: twin {params.hydro.model} vs analytic ({params.hydro.added_mass_form})",
            )
            out.record(figure)
        if stream is not None:
            from purcell_twin.output.recording import RunRecording  # lazy

            both = np.concatenate([twin.pose[:, :2], analytic.pose[:, :2]])
            RunRecording(stream, params, both).samples(twin)
            analytic_rec = RunRecording(
                stream, params, both, world="world/analytic", plots="plots/analytic", trail_rgb=(31, 119, 180)
            )
            analytic_rec.samples(analytic)
            analytic_rec.close()
        _say(
            args,
            f"compare ({args.mode}, twin {params.hydro.model}, analytic {params.hydro.added_mass_form}): "
            f"net displacement per cycle differs by {100 * summary['rel_diff_displacement']:.2f} % on average; "
            f"central links {1000 * summary['rms_distance_m']:.2f} mm apart (RMS), "
            f"{1000 * summary['max_distance_m']:.2f} mm at most",
        )
        return _serve_until_interrupted(server, args.stop)


WORKERS_PER_CORE = 4  # more worker processes than this only share the cores, and each holds a model in memory


def _check_workers(workers: int | None) -> None:
    """Refuse ``--workers`` below one or above four per core (None: the command's default)."""
    cores = os.cpu_count() or 1
    if workers is not None and not 1 <= workers <= WORKERS_PER_CORE * cores:
        raise ConfigError(
            f"--workers {workers}: expected 1 to {WORKERS_PER_CORE * cores} worker processes ({WORKERS_PER_CORE} "
            f"per core of this machine's {cores})"
        )


def cmd_reproduce(args) -> int:
    from purcell_twin.paper.reproduce import Setting, reproduce  # lazy

    params = _resolve(args)
    _check_workers(args.workers)
    presets = tuple(name.strip() for name in args.presets.split(",")) if args.presets else ()
    for name in presets:
        if name not in config.preset_names():
            raise ConfigError(f"--presets: {name!r} is not a preset ({', '.join(config.preset_names())})")
    out = outputs.prepare(args.out, args.force, args.command_line)
    out.write_text("params.toml", config.dumps(params, "toml"))
    report = reproduce(params, out, Setting.quick() if args.quick else Setting(), args.workers, presets, args.stop)
    print(f"purcell-twin: report written to {report}")
    return 0


def cmd_sweep(args) -> int:
    from purcell_twin.sweep import execution as sweep  # lazy: pyarrow, and dask for --executor dask
    from purcell_twin.sweep.spec import load_sweep

    _check_workers(args.workers)
    _refuse_unless(args.executor == "dask" or args.scheduler is None, "--scheduler", "it is the dask scheduler")
    if args.executor == "dask" and args.scheduler is None:
        raise ConfigError("--executor dask: give --scheduler ADDR, the address of the dask.distributed scheduler")
    _refuse_unless(args.executor == "local" or args.workers == 1, "--workers", "the dask cluster has its workers")
    spec = load_sweep(args.sweep)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(sweep.connect(args.scheduler)) if args.executor == "dask" else None
        out = sweep.prepare_out(spec, args.out, args.force, args.command_line)
        summary = sweep.run_sweep(spec, out, args.workers, client, args.stop)
    print(sweep.describe(summary))
    return EXIT_CODES.get(summary["status"], 0)


def cmd_calibrate(args) -> int:
    from purcell_twin.calibration.fit import calibrate  # lazy: scipy
    from purcell_twin.calibration.hypotheses import compare  # lazy
    from purcell_twin.calibration.report import describe, describe_comparison, write_comparison, write_report
    from purcell_twin.calibration.spec import load_targets  # lazy

    _check_workers(args.workers)
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    spec = load_targets(args.targets, args.plant)
    out = outputs.prepare(args.out, args.force, args.command_line)
    if spec.hypotheses:
        comparison, fits = compare(spec, workers, args.stop)
        print(describe_comparison(comparison, write_comparison(spec, comparison, fits, out)))
        return EXIT_CODES.get(comparison["status"], 0)
    summary = calibrate(spec, workers, args.stop)
    report = write_report(spec, summary, out)
    print(describe(summary, report))
    return EXIT_CODES.get(summary["status"], 0)


def cmd_optimise(args) -> int:
    from purcell_twin.optimise.report import describe, write_report  # lazy: scipy, matplotlib
    from purcell_twin.optimise.spec import load_spec  # lazy
    from purcell_twin.optimise.study import optimise  # lazy

    _check_workers(args.workers)
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    spec = load_spec(args.spec)
    out = outputs.prepare(args.out, args.force, args.command_line)
    result = optimise(spec, workers, args.stop)
    report = write_report(spec, result, out)
    print(describe(result["summary"], report))
    return EXIT_CODES.get(result["summary"]["status"], 0)


def _serve_until_interrupted(server, token: stop.StopToken) -> int:
    """With --serve, keep the web viewer up after the run until Ctrl-C or SIGTERM."""
    if server is None:
        return 0
    print(f"purcell-twin: serving the recording at {server.url} (Ctrl-C to stop)", file=sys.stderr)
    try:
        while server.process.poll() is None:
            token.check()
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    return 0


def _emit(summary: Mapping[str, Any], path: str | None, files: _Outputs) -> None:
    """The JSON summary to stdout (``--json -``) or to the --json file."""
    if path == "-":
        print(outputs.strict_json(summary), end="")
    elif files.json is not None:
        files.json.write_json(summary)


def _steady_line(steady: Steady | None, reason: str | None) -> str:
    """The steady gait's figure for the result line, saying which cycles it is the mean of, or why it has none."""
    if steady is None:
        return str(reason)
    first, last = steady["cycles"]  # a steady run has at least STEADY_CYCLES cycles: first < last
    which = f"mean of cycles {first}-{last}, past the start from rest"
    cost = steady["cost_of_transport"]
    energy = "" if cost is None else f", cost of transport {cost:.3g}"
    return (
        f"steady dx per cycle {steady['dx_per_cycle_m'] * 1000:.2f} mm, speed {steady['speed_mps'] * 100:.2f} cm/s"
        f"{energy} ({which})"
    )


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors, and defaults shown in --help where an option has one."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _DefaultsFormatter(argparse.RawDescriptionHelpFormatter):
    def _get_help_string(self, action):
        text = action.help or ""
        if action.default not in (None, False, [], argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text


@functools.cache
def _default_params():
    return config.load()


def _param_help(text: str, dotted: str) -> str:
    """An option's help with the parameter it sets and that parameter's unit and default."""
    meta = config.field_meta(dotted)
    default = config.get(_default_params(), dotted)
    unit = "" if meta["unit"] == "-" else f" {meta['unit']}"
    return (
        f"{text} (sets {dotted}; default {default:g}{unit} in preset {config.DEFAULT_PRESET})"
        if isinstance(default, float)
        else f"{text} (sets {dotted}; default {default} in preset {config.DEFAULT_PRESET})"
    )


def _param_option(parser, flag: str, dotted: str, text: str, **kwargs) -> None:
    """An option that sets one parameter; its choices, unit and default come from the parameter itself."""
    meta = config.field_meta(dotted)
    if meta["kind"] == "choice":
        kwargs["choices"] = meta["options"]
    action = parser.add_argument(flag, help=_param_help(text, dotted), **kwargs)
    parser.set_defaults(param_options={**(parser.get_default("param_options") or {}), action.dest: dotted})


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="purcell-twin",
        description="A digital twin of a motor-driven Purcell three-link swimmer: "
        "gaits, motors, path following, twin against model.",
        epilog=f"presets: {', '.join(config.preset_names())}. Exit codes: 0 done, 2 bad input, "
        "3 diverged, 130 Ctrl-C, 143 SIGTERM.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {outputs.package_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("params", help="print the fully resolved parameter set")
    _add_param_args(p)
    p.add_argument(
        "--format",
        choices=("toml", "json", "table"),
        default="toml",
        help="toml or json (both loadable with --params), or a table with units and provenance",
    )
    p.set_defaults(func=cmd_params)

    g = sub.add_parser("gait", help="run whole cycles of a gait, open loop, on either plant")
    _add_param_args(g)
    _param_option(g, "--plant", "gait.plant", "plant")
    _param_option(g, "--regime", "sim.regime", "analytic model regime")
    _param_option(g, "--hydro", "hydro.model", "twin fluid model")
    _add_gait_args(g)
    g.add_argument(
        "--current",
        type=float,
        nargs=2,
        metavar=("VX", "VY"),
        help="uniform current, m/s (sets fluid.current_x_mps and fluid.current_y_mps)",
    )
    _add_run_args(g)
    g.set_defaults(func=cmd_gait)

    m = sub.add_parser("motor", help="identify both motors on the twin, design the PD, measure step and ramp")
    _add_param_args(m)
    _add_run_args(m)
    m.set_defaults(func=cmd_motor)

    c = sub.add_parser("compare", help="the same gait on the twin and on the analytic model, with the differences")
    _add_param_args(c)
    c.add_argument(
        "--mode",
        choices=("replay", "reference"),
        default="replay",
        help="replay: the analytic model moves its joints as the twin's did; reference: both from the gait",
    )
    _param_option(c, "--hydro", "hydro.model", "twin fluid model")
    _param_option(c, "--form", "hydro.added_mass_form", "added-mass form of both")
    _add_gait_args(c)
    _add_run_args(c)
    c.set_defaults(func=cmd_compare)

    r = sub.add_parser("reproduce", help="regenerate the analogues of the paper's results into DIR/report.md")
    _add_param_args(r)
    r.add_argument("--out", metavar="DIR", required=True, help="folder for report.md, figures, tables, recordings")
    r.add_argument("--force", action="store_true", help="replace a previous run's outputs in --out (only those)")
    r.add_argument("--quick", action="store_true", help="a reduced study (few cycles, short paths), for tests")
    r.add_argument("--workers", type=int, metavar="N", help="worker processes, at least 1 (default: one per core)")
    r.add_argument(
        "--presets",
        metavar="A,B,...",
        help="also a column per preset: the paper's numbers against each, e.g. prototype,paper-sim,prototype-pool",
    )
    r.set_defaults(func=cmd_reproduce)

    w = sub.add_parser("sweep", help="run a command over a grid or samples of parameters into DIR/sweep.parquet")
    w.add_argument("sweep", metavar="SWEEP.toml", help="the sweep: command, base, design, axes, repetitions")
    w.add_argument("--out", metavar="DIR", required=True, help="folder for sweep.parquet and sweep.toml")
    w.add_argument("--force", action="store_true", help="replace a previous run's outputs in --out (only those)")
    w.add_argument("--workers", type=int, metavar="N", default=1, help="local worker processes (default 1)")
    w.add_argument("--executor", choices=("local", "dask"), default="local", help="a local process pool, or dask")
    w.add_argument("--scheduler", metavar="ADDR", help="the dask.distributed scheduler, e.g. tcp://host:8786")
    w.set_defaults(func=cmd_sweep)

    k = sub.add_parser("calibrate", help="fit parameters to measured experiments; DIR/calibration.md, fitted.toml")
    k.add_argument("targets", metavar="TARGETS.toml", help="the experiments, their measurements, the free parameters")
    k.add_argument(
        "--plant",
        choices=config.field_meta("gait.plant")["options"],
        help="plant of every experiment (default: the file's)",
    )
    k.add_argument("--out", metavar="DIR", required=True, help="folder for the report, fitted.toml and the figure")
    k.add_argument("--force", action="store_true", help="replace a previous run's outputs in --out (only those)")
    k.add_argument("--workers", type=int, metavar="N", help="worker processes, at least 1 (default: one per core)")
    k.set_defaults(func=cmd_calibrate)

    o = sub.add_parser(
        "optimise", help="search a gait family for speed or cost of transport; DIR/report.md, optimum.toml"
    )
    o.add_argument("spec", metavar="SPEC.toml", help="the plant, objective, family, budget, fixed overrides, limits")
    o.add_argument("--out", metavar="DIR", required=True, help="folder for the report, optimum.toml and the figures")
    o.add_argument("--force", action="store_true", help="replace a previous run's outputs in --out (only those)")
    o.add_argument("--workers", type=int, metavar="N", help="worker processes, at least 1 (default: one per core)")
    o.set_defaults(func=cmd_optimise)

    f = sub.add_parser("follow", help="follow a path with the event-triggered controller (or open loop)")
    _add_param_args(f)
    _param_option(f, "--plant", "follow.plant", "plant")
    _param_option(f, "--hydro", "hydro.model", "twin fluid model")
    _param_option(
        f,
        "--path",
        "follow.path",
        "a scenario, or a .csv/.toml file of waypoints in m (e.g. examples/pool_path.csv)",
        metavar="straight|inclined|combined|FILE",
    )
    _param_option(f, "--threshold", "follow.threshold_m", "event threshold e_th", type=float, metavar="M")
    _param_option(f, "--correction", "follow.correction", "rotate after events (the paper's), or steer every cycle")
    _param_option(
        f,
        "--eval-every",
        "follow.eval_every",
        "evaluate the trigger every N translation primitives",
        type=int,
        metavar="N",
    )
    _param_option(
        f,
        "--open-loop",
        "follow.open_loop",
        "translation only, after the initial alignment",
        action="store_const",
        const=True,
    )
    _param_option(f, "--mocap-rate", "mocap.rate_hz", "motion-capture rate", type=float, metavar="HZ")
    _param_option(
        f, "--mocap-delay", "mocap.delay_s", "latency from capture to the controller", type=float, metavar="S"
    )
    _param_option(
        f, "--mocap-noise", "mocap.noise_m", "standard deviation of the position noise", type=float, metavar="M"
    )
    _param_option(f, "--mocap-loss", "mocap.loss", "probability that a sample is lost", type=float, metavar="P")
    _param_option(f, "--seed", "mocap.seed", "seed of the motion-capture noise and losses", type=int, metavar="N")
    _add_run_args(f)
    f.set_defaults(func=cmd_follow)
    return parser


def _add_gait_args(parser: argparse.ArgumentParser) -> None:
    """The gait options of ``gait`` and ``compare`` (each overrides its ``gait.*`` parameter)."""
    _param_option(parser, "--gait", "gait.kind", "gait in shape space")
    parser.add_argument(
        "--corners", metavar="A1,A2;A1,A2;...", help="polygon corners in rad, with --gait polygon (sets gait.corners)"
    )
    _param_option(parser, "--direction", "gait.direction", "sense of traversal")
    _param_option(parser, "--amplitude", "gait.amplitude_rad", "amplitude", type=float, metavar="RAD")
    _param_option(parser, "--period", "gait.period_s", "period", type=float, metavar="S")
    _param_option(parser, "--cycles", "gait.cycles", "whole cycles", type=int, metavar="N")


def _resolve_gait(args, extra: dict | None = None):
    """The parameters of a command with the gait options; --corners (``gait.corners``) applies to a polygon
    gait only (the other gait options set their parameters themselves)."""
    from controllers.gaits import parse_corners  # lazy

    corners = {} if args.corners is None else {"gait.corners": parse_corners(args.corners)}
    params = _resolve(args, {**corners, **(extra or {})})
    kind = params.gait.kind
    _refuse_unless(
        args.corners is None or kind == "polygon",
        "--corners",
        f"it gives a polygon gait's corners, and the gait is {kind} (add --gait polygon)",
    )
    _refuse_unless(
        args.amplitude is None or kind not in ("polygon", "fourier"),
        "--amplitude",
        f"a {kind} gait's shape is its gait.{'corners' if kind == 'polygon' else 'fourier'}, not an amplitude",
    )
    return params


DEFAULT_BIND = "127.0.0.1"


def _add_run_args(parser: argparse.ArgumentParser) -> None:
    """The summary, run outputs and rerun viewing, shared by every command that simulates."""
    parser.add_argument(
        "--json",
        metavar="PATH",
        help="write the JSON summary here ('-' for stdout; an existing "
        "file is replaced only if it is a previous summary)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="write params.toml, summary.json, series.npz and figures into this folder (new or empty)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="let --out be a folder holding a previous run's outputs (only those), and replace them",
    )
    view = parser.add_argument_group("rerun (headless unless one of these is given)")
    view.add_argument("--rrd", metavar="PATH", help="save the rerun recording to this .rrd file")
    view.add_argument("--spawn", action="store_true", help="stream to a native rerun viewer (needs a display)")
    view.add_argument(
        "--serve",
        action="store_true",
        help="serve a web viewer and print its URL; after the run it keeps serving until Ctrl-C",
    )
    view.add_argument(
        "--bind",
        default=DEFAULT_BIND,
        metavar="ADDR",
        help="address --serve's web viewer listens on (127.0.0.1: this machine only)",
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    args.command_line = ["purcell-twin", *argv]
    args.stop = stop.StopToken()
    previous = stop.install(args.stop)  # Ctrl-C and SIGTERM: stop requests, raised at the run's check points
    try:
        code = args.func(args)
        if code == 0:
            args.stop.check()  # a stop asked for after the run's last check point: its outputs are whole
        return code
    except ConfigError as exc:
        print(f"purcell-twin: error: {exc}", file=sys.stderr)
        return 2
    except SimulationDiverged as exc:
        print(f"purcell-twin: simulation diverged: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        status = stop_status(exc)
        print(f"purcell-twin: {status}", file=sys.stderr)
        return EXIT_CODES[status]
    finally:
        stop.uninstall(previous)


if __name__ == "__main__":
    sys.exit(main())
