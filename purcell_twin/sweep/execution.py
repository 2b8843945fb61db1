"""Run a sweep: every run of a SWEEP.toml on a local process pool or a dask.distributed cluster, one Parquet
row per run (its overrides, the command's scalar metrics, status, error, wall time), written as runs finish,
so that Ctrl-C leaves a valid table and a rerun skips the finished runs."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from purcell_twin.output import outputs
from purcell_twin.runs.commands import evaluate, guarded, metrics
from purcell_twin.runs.pool import run_pool
from purcell_twin.settings import config
from purcell_twin.sweep.spec import Run, SweepSpec
from twin.errors import ConfigError, stop_status
from twin.stop import StopToken

TABLE, SPEC = "sweep.parquet", "sweep.toml"
CONNECT_S = 4.0  # how long a dask scheduler may take to connect (and 2 s more to answer) before a sweep is refused
SAVE_EVERY_S = 1.0  # the table is rewritten at most this often while runs finish (and at the end)


def execute(command: str, preset: str, dotted: dict) -> dict:
    """One run, in a worker: its row. A run that fails or diverges is a row with its status and error; it
    does not stop the sweep."""
    return guarded(lambda: metrics(evaluate(command, config.load(preset, dotted=dotted))))


class Table:
    """The sweep's rows by run id, saved whole (temporary name, then rename) as Parquet into the run folder, in the
    sweep's order of its runs (``order``, their ids), whatever order they finish in."""

    def __init__(self, folder: outputs.RunFolder, order: list[str]):
        self.folder, self.path = folder, folder.path / TABLE
        self.rank = {key: k for k, key in enumerate(order)}
        self.rows, self.saved = {}, time.perf_counter()
        if self.path.exists():
            self.rows = {row["run_id"]: row for row in pq.read_table(self.path).to_pylist()}

    def add(self, run: Run, row: dict) -> None:
        self.rows[run.run_id] = {"run_id": run.run_id, **{f"param.{k}": v for k, v in run.dotted.items()}, **row}
        if time.perf_counter() - self.saved >= SAVE_EVERY_S:
            self.save()

    def save(self) -> None:
        ordered = sorted(
            self.rows.values(), key=lambda row: (self.rank.get(row["run_id"], len(self.rank)), row["run_id"])
        )
        columns: dict = {}
        for row in ordered:
            columns.update(dict.fromkeys(row))
        rows = [{name: row.get(name) for name in columns} for row in ordered]
        table = pa.Table.from_pylist(rows) if rows else pa.table({"run_id": pa.array([], pa.string())})
        self.folder.write_whole(TABLE, lambda fh: pq.write_table(table, fh))
        self.saved = time.perf_counter()


def prepare_out(spec: SweepSpec, out: str, force: bool, command: list[str]) -> outputs.RunFolder:
    """The output folder: a folder holding this same sweep is resumed; otherwise it must be new, empty, or
    (with --force) hold only a previous run's outputs, which are replaced."""
    folder = Path(out)
    kept = folder / SPEC
    if kept.is_file() and not kept.is_symlink() and not force:
        if kept.read_bytes() != spec.source.encode():
            raise ConfigError(f"--out {out}: holds another sweep ({SPEC} differs); give a new folder, or --force")
        return outputs.prepare_resume(folder, (SPEC, TABLE), command)
    return outputs.prepare(folder, force, command)


@contextlib.contextmanager
def connect(scheduler: str) -> Iterator:
    """A dask.distributed client of the scheduler at ``scheduler``, connected before any output is made; one
    line if dask is not installed, the address is malformed or nothing answers there within CONNECT_S."""
    try:
        from distributed import Client  # dask loads only for --executor dask
    except ImportError:
        raise ConfigError(
            "--executor dask: dask.distributed is not installed (pip install 'purcell-twin[cluster]')"
        ) from None
    attempt: dict = {}

    def connect_client() -> None:
        try:
            attempt["client"] = Client(scheduler, timeout=f"{CONNECT_S}s")
        except BaseException as exc:  # whatever answered there, and however it failed, is reported below
            attempt["error"] = exc

    # the client's own timeout covers the connection, not the handshake: a server that accepts and never
    # answers as a scheduler would hold it for ever, so the attempt has a deadline of its own
    thread = threading.Thread(target=connect_client, daemon=True, name="purcell-twin dask connect")
    thread.start()
    thread.join(CONNECT_S + 2.0)
    error = attempt.get("error")
    if isinstance(error, ValueError | TypeError):
        raise ConfigError(
            f"--scheduler {scheduler}: not a scheduler address ({error}); give one such as tcp://host:8786"
        ) from None
    if "client" not in attempt:
        why = "no reply" if error is None else f"{type(error).__name__}: {(str(error) or 'no reply').splitlines()[0]}"
        raise ConfigError(
            f"--scheduler {scheduler}: no dask scheduler answered there within {CONNECT_S + 2.0:g} s ({why}); "
            "give the address of a running scheduler, such as tcp://host:8786"
        ) from None
    client = attempt["client"]
    with client:
        yield client


def run_sweep(
    spec: SweepSpec, folder: outputs.RunFolder, workers: int, client=None, stop: StopToken | None = None
) -> dict:
    """Every run not in the folder's table yet, on a local pool of ``workers`` or on the dask ``client``'s
    cluster; the counts and the status of the sweep."""
    folder.write_text(SPEC, spec.source)
    runs = {run.run_id: run for run in spec.runs()}
    table = Table(folder, list(runs))
    pending = {key: run for key, run in runs.items() if key not in table.rows}
    status = "completed"
    try:
        if client is not None:
            _on_dask(spec, pending, table, client, stop or StopToken())
        elif pending:
            jobs = {key: (execute, spec.command, spec.preset, run.dotted) for key, run in pending.items()}
            run_pool(jobs, workers, on_result=lambda key, row: table.add(pending[key], row), stop=stop)
    except KeyboardInterrupt as exc:
        status = stop_status(exc)
    finally:
        table.save()
    done = [row for key, row in table.rows.items() if key in runs]
    return {
        "status": status,
        "runs": len(runs),
        "skipped_as_finished": len(runs) - len(pending),
        "finished": len(done),
        "by_status": {s: sum(row["status"] == s for row in done) for s in sorted({r["status"] for r in done})},
        "table": str(folder.path / TABLE),
    }


def _on_dask(spec: SweepSpec, pending: dict, table: Table, client, stop: StopToken) -> None:
    """Submit the runs to the dask.distributed cluster of ``client`` (the user's) and take their rows as they
    finish; on Ctrl-C or SIGTERM the runs not finished are cancelled."""
    from distributed import as_completed  # dask loads only for --executor dask

    futures = {
        client.submit(execute, spec.command, spec.preset, run.dotted, key=f"purcell-twin-{key}", pure=False): key
        for key, run in pending.items()
    }
    finished = as_completed(list(futures))
    try:
        with tqdm(total=len(futures), desc="runs", unit="run", delay=2.0, leave=False, disable=None) as bar:
            while not finished.is_empty():
                stop.check()
                if not finished.has_ready():
                    time.sleep(0.1)
                    continue
                for future in finished.next_batch(block=False):
                    key = futures[future]
                    table.add(pending[key], future.result())
                    bar.update()
    finally:
        client.cancel([f for f in futures if not f.done()])


def describe(summary: dict) -> str:
    """The result line of a sweep."""
    counts = ", ".join(f"{n} {s}" for s, n in summary["by_status"].items()) or "none"
    return (
        f"sweep {summary['status']}: {summary['finished']} of {summary['runs']} runs in the table ({counts}; "
        f"{summary['skipped_as_finished']} finished before): {summary['table']}"
    )
