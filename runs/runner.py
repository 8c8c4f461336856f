"""The batch runner: an experiment's runs in parallel local processes, into one results folder.

Each finished run is checkpointed (``.progress/<run>.json``, written after its
trajectories), so an interrupted experiment resumes where it stopped; the
tables are assembled from the checkpoints in run order, so ``--jobs`` never
changes a byte.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import tomli_w
from pydantic import ValidationError
from tqdm import tqdm

from runs import branching
from runs.results import (
    dict_rows,
    discard_in_flight,
    flatten,
    manifest,
    write_bytes,
    write_csv,
    write_csv_gz,
    write_json,
    write_toml,
)
from runs.scenarios import RunResult, expand, get_scenario
from runs.spec import ExperimentSpec, RunSpec, SpecError, sample
from runs.watch import Watch
from testbed.recording import TRAJECTORY_COLUMNS

PROGRESS = ".progress"


@dataclass
class Summary:
    runs: int
    ran: int
    skipped: int
    statuses: dict[str, int]
    wall_s: float
    sim_s: float

    def line(self) -> str:
        counts = " ".join(f"{k}={v}" for k, v in sorted(self.statuses.items()))
        rtf = self.sim_s / self.wall_s if self.wall_s > 0 else 0.0
        return (f"runs={self.runs} ran={self.ran} skipped={self.skipped} {counts} "
                f"wall_s={self.wall_s:.2f} sim_s={self.sim_s:.1f} rtf={rtf:.0f}")


def execute(run: RunSpec) -> tuple[RunSpec, RunResult]:
    """Run one run; an exception becomes an ``error`` result carrying its traceback."""
    try:
        with Watch(run) as watch:  # LED states and tracker fixes, when the run records them
            result = get_scenario(run.scenario).run(run)
        result.files.update(watch.files())
        return run, result
    except Exception:
        return run, RunResult(status="error", metrics={}, robots=[], extra={"traceback": traceback.format_exc()})


def execute_group(runs: list[RunSpec]) -> list[tuple[RunSpec, RunResult]]:
    """Run a group of runs that differ only in their scenario's late parameters (``runs.branching``), sharing
    their start where it can; each outcome is ``execute``'s."""
    return branching.run_group(runs, execute)


def resolved_toml(spec: ExperimentSpec) -> dict[str, Any]:
    """The experiment as resolved, without ``--runs``: a folder holds one experiment, however many of its
    runs have been run into it."""
    return tomllib.loads(tomli_w.dumps(spec.model_dump(mode="json", exclude_none=True, exclude={"max_runs"})))


def loaded_files(runs: list[RunSpec]) -> dict[str, str]:
    """The sha256 of every file a run's parameters name (``*_file``, and ``*_profile`` by name or path):
    their contents decide the results as much as the experiment file does."""
    from radio.profiles import profile_path

    names: set[tuple[str, str]] = set()
    for run in runs:
        for key, value in run.params.model_dump(mode="json").items():
            if isinstance(value, str) and value and (key.endswith("_file") or key.endswith("_profile")):
                names.add((key, value))
    digests = {}
    for key, value in sorted(names):
        try:
            path = profile_path(value) if key.endswith("_profile") else Path(value)
            digests[f"{key}={value}"] = hashlib.sha256(path.read_bytes()).hexdigest()
        except (OSError, ValueError):
            continue  # the scenario's check has reported what it could not read
    return digests


def flat_params(run: RunSpec) -> dict[str, Any]:
    return flatten(run.params.model_dump(mode="json"))


def shown_parameters(runs: list[RunSpec]) -> list[str]:
    """The parameter columns of ``runs.csv``: those some run of the experiment sets away from the scenario's
    default (the swept ones among them). The others, the same default in every run, are in ``params.csv``,
    so the columns that tell runs apart come first and the metrics are not 60 columns to the right."""
    if not runs:
        return []
    try:
        default = flatten(get_scenario(runs[0].scenario).Params().model_dump(mode="json"))
    except ValidationError:  # a scenario with required parameters: every one was chosen
        default = {}
    order: dict[str, None] = {}  # parameter order, first seen (a table set in some runs only adds columns)
    shown: set[str] = set()
    for run in runs:
        for key, value in flat_params(run).items():
            order.setdefault(key)
            if default.get(key) != value:
                shown.add(key)
    return [k for k in order if k in shown]


def prepare(spec: ExperimentSpec, out: Path, command: list[str],
            transport: dict[str, Any] | None = None) -> tuple[list[RunSpec], list[str]]:
    """Validate everything, then create (or check, when resuming) the results folder. Returns the runs to
    have, and the parameter columns ``runs.csv`` shows (from the whole experiment, whatever ``--runs``).
    ``transport`` says how the agents ran (in this process, or live over zenoh) for the manifest; the
    tables are the same either way."""
    every = expand(spec.model_copy(update={"max_runs": None}))
    runs = sample(every, spec.max_runs) if spec.max_runs else every
    resolved = resolved_toml(spec)
    files = loaded_files(every)
    existing = out / "experiment.toml"
    if existing.exists():
        if tomllib.loads(existing.read_text()) != resolved:
            raise SpecError("--out", f"{out} holds the results of a different experiment; choose another folder")
        before = json.loads((out / "manifest.json").read_text()).get("files") if (out / "manifest.json").exists() \
            else None  # folders made before manifests held the files' digests resume unchecked
        changed = sorted(k for k in (before or {}).keys() | files.keys() if before.get(k) != files.get(k)) \
            if before is not None else []
        if changed:
            raise SpecError("--out", f"{out} was made with other contents of {', '.join(changed)}; rerun into "
                            "another folder (or restore the file)")
    else:
        write_toml(existing, resolved)
    write_json(out / "manifest.json", {**manifest(spec.seed, command), "files": files,
                                       "transport": transport or {"kind": "in_process"}})
    for stale in out.rglob(".*.tmp"):  # an atomic write cut short by a kill: the file it was for was never made
        stale.unlink()
    return runs, shown_parameters(every)


def save_run(out: Path, run: RunSpec, result: RunResult) -> None:
    if result.trajectories is not None:
        write_csv_gz(out / "trajectories" / f"{run.run_id}.csv.gz", TRAJECTORY_COLUMNS, result.trajectories)
    if result.messages is not None:
        write_csv_gz(out / "messages" / f"{run.run_id}.csv.gz", result.message_columns, result.messages)
    for relative, data in sorted(result.files.items()):
        write_bytes(out / relative, data)
    if "traceback" in result.extra:
        (out / "logs").mkdir(exist_ok=True)
        (out / "logs" / f"{run.run_id}.log").write_text(result.extra["traceback"])
    row = {"run_id": run.run_id, "scenario": run.scenario, "replicate": run.replicate, "seed": run.seed,
           "status": result.status, **result.metrics}
    robots = [{"run_id": run.run_id, **r} for r in result.robots]
    write_json(out / PROGRESS / f"{run.run_id}.json", {"row": row, "robots": robots, "sim_time_s": result.sim_time_s},
               sort_keys=False)  # key order is column order


RUN_COLUMNS = ("run_id", "scenario", "replicate", "seed", "status")
"""The first columns of ``runs.csv``; the shown parameters follow, then the scenario's metrics."""


def assemble(out: Path, runs: list[RunSpec], shown: list[str]) -> list[RunSpec]:
    """The tables from the checkpoints, in run order; runs without one (an interrupted experiment) are left
    out. ``runs.csv`` holds the ``shown`` parameters, ``params.csv`` every parameter. Returns the runs
    written."""
    rows, params, robots, written = [], [], [], []
    for run in runs:
        path = out / PROGRESS / f"{run.run_id}.json"
        if not path.exists():
            continue
        done = json.loads(path.read_text())
        values = flat_params(run)
        row = {k: v for k, v in done["row"].items() if k not in values}  # checkpoints of older versions held them
        rows.append({**{k: row.pop(k) for k in RUN_COLUMNS}, **{k: values.get(k) for k in shown}, **row})
        params.append({"run_id": run.run_id, **values})
        robots.extend(done["robots"])
        written.append(run)
    write_csv(out / "runs.csv", *dict_rows(rows))
    write_csv(out / "params.csv", *dict_rows(params))
    write_csv(out / "robots.csv", *dict_rows(robots))
    return written


@contextlib.contextmanager
def exit_on_second_interrupt(before_exit: Callable[[], None] = lambda: None) -> Iterator[None]:
    """While the finished runs are being kept and the workers stopped, Ctrl-C or SIGTERM ends the process at
    once with 128 + the signal (main thread only), after ``before_exit`` (which must not block: it kills the
    workers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def leave(signum: int, _: object) -> None:
        before_exit()
        discard_in_flight()
        os._exit(128 + signum)
    previous = {sig: signal.signal(sig, leave) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, before in previous.items():
            signal.signal(sig, before)


@contextlib.contextmanager
def second_interrupt_exits() -> Iterator[dict[str, int]]:
    """For a command line: the first Ctrl-C or SIGTERM (what ``kill`` and batch schedulers send) interrupts as
    Ctrl-C does (``run_experiment`` keeps what finished and stops its workers, where SIGTERM's default would
    end the parent alone and leave them running), any later one, however soon, ends the process at once
    (128 + the signal) instead of a traceback from wherever it lands on the way out (main thread only).
    Yields ``{"signal": n}``, n the signal that interrupted (0: none)."""
    state = {"signal": 0}
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def handler(signum: int, _: object) -> None:
        if state["signal"]:
            discard_in_flight()  # a results file being replaced keeps its previous content, and no temporary
            os._exit(128 + signum)
        state["signal"] = signum
        raise KeyboardInterrupt
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield state
    finally:
        if not state["signal"]:
            for sig, before in previous.items():
                signal.signal(sig, before)


def _ignore_interrupts() -> None:
    """In worker processes: Ctrl-C reaches the whole process group; only the parent acts on it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalRuns:
    """Runs in ``jobs`` spawned local processes (in this process when ``jobs`` is 1).

    Runs that differ only in parameters their scenario reads late share their start (``runs.branching``;
    ``share_starts`` off: every run from its own start, the same results): a worker takes such a group at a
    time. On an interrupt the parent takes the results that have finished, then ``stop`` terminates the
    workers at once: queued runs are not started and the run or group a worker was in is dropped (it reruns
    on resume)."""

    def __init__(self, jobs: int | None = None, share_starts: bool = True) -> None:
        self.jobs = jobs or os.cpu_count() or 1
        self.share_starts = share_starts
        self._pool: Any = None
        self._pending: Any = None

    def __enter__(self) -> LocalRuns:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def results(self, todo: list[RunSpec]) -> Iterator[tuple[RunSpec, RunResult]]:
        work = branching.groups(todo) if self.share_starts else [[run] for run in todo]
        if self.jobs <= 1 or len(work) <= 1:
            for group in work:
                yield from execute_group(group)
            return
        context = multiprocessing.get_context("spawn")
        self._pool = context.Pool(min(self.jobs, len(work)), initializer=_ignore_interrupts)
        self._pending = self._pool.imap_unordered(execute_group, work, chunksize=1)
        for outcomes in self._pending:
            yield from outcomes
        self._pool.close()
        self._pool.join()
        self._pool = self._pending = None

    def finished(self) -> list[tuple[RunSpec, RunResult]]:
        """Results that have arrived but were not handed over yet (called after an interrupt)."""
        out = []
        while self._pending is not None:
            try:
                out.extend(self._pending.next(timeout=0))
            except (multiprocessing.TimeoutError, StopIteration):
                break
        return out

    def stop(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
        self._pool = self._pending = None

    def kill(self) -> None:
        """SIGKILL the workers without waiting (a second Ctrl-C while ``stop`` runs)."""
        for worker in getattr(self._pool, "_pool", None) or ():
            with contextlib.suppress(OSError, ValueError, AttributeError):
                os.kill(worker.pid, signal.SIGKILL)


class ProgressLines:
    """Progress for a log or a pipe (stderr not a terminal): a line at every 5 % of the runs or every 10 s,
    whichever comes later, and one at the end."""

    def __init__(self, total: int, name: str, stream: Any = None, every_s: float = 10.0) -> None:
        self.total, self.name, self.stream, self.every_s = total, name, stream or sys.stderr, every_s
        self.done, self.start = 0, time.monotonic()
        self.last_line, self.last_count = self.start, 0

    def update(self, n: int = 1) -> None:
        self.done += n
        now = time.monotonic()
        step = max(1, math.ceil(self.total / 20))
        if self.done == self.total or (now - self.last_line >= self.every_s and self.done - self.last_count >= step):
            elapsed = now - self.start
            left = elapsed / self.done * (self.total - self.done)
            print(f"{self.name}: {self.done}/{self.total} runs ({self.done / self.total:.0%}), "
                  f"{elapsed:.0f} s elapsed, about {left:.0f} s left", file=self.stream, flush=True)
            self.last_line, self.last_count = now, self.done

    def close(self) -> None:
        pass


def progress_bar(total: int, name: str, enabled: bool) -> Any:
    """tqdm's bar on a terminal, plain lines elsewhere (``make run`` piped, CI logs), nothing if disabled. Without
    tqdm's monitor thread (it even starts for a disabled bar): with ``--jobs 1`` the runs are in this process,
    which ``runs.branching`` forks only while it has no other thread."""
    if enabled and total and not sys.stderr.isatty():
        return ProgressLines(total, name)
    tqdm.monitor_interval = 0
    return tqdm(total=total, desc=name, unit="run", disable=not enabled, leave=False)


class Backend(Protocol):
    def __enter__(self) -> Backend: ...
    def __exit__(self, *exc: object) -> None: ...
    def results(self, todo: list[RunSpec]) -> Iterator[tuple[RunSpec, RunResult]]: ...
    def finished(self) -> list[tuple[RunSpec, RunResult]]: ...
    def stop(self) -> None:
        """After an interrupt, once ``finished`` is taken: no run goes on (leaving the block closes the rest)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during ``run_experiment``: ``finished`` runs are checkpointed and in the tables."""

    def __init__(self, finished: int, total: int) -> None:
        super().__init__(f"{finished} of {total} runs finished")
        self.finished, self.total = finished, total


TABLES_EVERY_S = 60.0
"""While an experiment runs, runs.csv and robots.csv are rewritten with what has finished this often, so a
long sweep can be looked at before it ends (the final tables replace them)."""


def run_experiment(spec: ExperimentSpec, out: Path, jobs: int | None = None, command: Iterable[str] = (),
                   progress: bool = True, backend: Backend | None = None,
                   tables_every_s: float = TABLES_EVERY_S, share_starts: bool = True) -> Summary:
    """Every run not yet checkpointed in ``out``, on ``backend`` (default: ``jobs`` local processes, runs that
    can share their start unless ``share_starts`` is off: ``LocalRuns``).

    The backend is opened before anything is written, so an unreachable cluster leaves no folder behind.
    """
    start = time.perf_counter()
    with backend or LocalRuns(jobs, share_starts) as runner:
        runs, shown = prepare(spec, out, list(command))
        done = {p.stem for p in (out / PROGRESS).glob("*.json")} if (out / PROGRESS).exists() else set()
        todo = [r for r in runs if r.run_id not in done]
        statuses: dict[str, int] = {}
        sim_s = 0.0
        bar = progress_bar(len(todo), spec.name, progress)
        tables_at = time.monotonic()
        try:
            for run, result in runner.results(todo):
                save_run(out, run, result)
                statuses[result.status] = statuses.get(result.status, 0) + 1
                sim_s += result.sim_time_s
                bar.update()
                if time.monotonic() - tables_at >= tables_every_s:
                    assemble(out, runs, shown)
                    tables_at = time.monotonic()
        except KeyboardInterrupt:
            # keep what finished and stop the workers; a second Ctrl-C meanwhile leaves at once (every file
            # is written atomically, so it cannot leave half a file)
            with exit_on_second_interrupt(getattr(runner, "kill", lambda: None)):
                for run, result in runner.finished():
                    save_run(out, run, result)
                runner.stop()
                bar.close()
                written = assemble(out, runs, shown)
            raise Interrupted(len(written), len(runs)) from None
        finally:
            bar.close()
    assemble(out, runs, shown)
    return Summary(len(runs), len(todo), len(runs) - len(todo), statuses, time.perf_counter() - start, sim_s)
