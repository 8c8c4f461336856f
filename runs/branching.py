"""Runs that differ only in parameters that take effect late share their start: simulated once, then forked.

An experiment's runs of one replicate share its seed (common random numbers,
``runs.spec.run_seed``), so two runs that differ only in a parameter the
simulation first reads at some moment are the same simulation, bit for bit,
until that moment. Seed 002's protocol is made of such runs: the four runs of
a replicate and scheme are one run through the random phase (``first`` is
read when phase 1 starts), and the two with the same first configuration are
one run until it is complete (``second`` is read when phase 2 starts). A
scenario that names such parameters (``late_params``, in the order they take
effect) and takes a ``branches`` argument runs a group of them once: where a
parameter takes effect it calls ``Branches.split``, which forks the process
(``os.fork``: the whole simulation as it stands, SimPy's generators and
Chipmunk's space included) once for each other value the group holds; each
child goes on with its value, hands its results up a pipe when its runs end
and exits, while the parent waits for it and then goes on with the first
value. One process of a group runs at a time, so ``--jobs`` still says how
many cores are busy.

Every run's result is the one it has when run alone (tested, byte for byte,
on the lamp's tables); what a group saves is the repeated start. Where a fork
is not safe (not Linux, or other threads in the process: a Dask worker, a
progress bar's monitor) or a run records LEDs or fixes (``runs.watch`` keys
them by run), runs are simulated alone. A child that fails leaves its runs
without a result; those are run alone afterwards, so an error is reported as
it would be without sharing. The unit of work a worker returns is the group:
an interrupted group is rerun whole on resume.
"""

from __future__ import annotations

import ctypes
import json
import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

from runs.scenarios import RunResult, get_scenario
from runs.spec import RunSpec

Outcome = tuple[RunSpec, RunResult]


def can_fork() -> bool:
    """Whether this process may fork mid-run: Linux (a child dies with its parent: ``PR_SET_PDEATHSIG``) and
    no other thread (a thread holding a lock at the fork would leave it held in the child for good)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


def late_params(scenario: str) -> tuple[str, ...]:
    """The parameters ``scenario`` reads only from some moment on, in that order (its ``late_params``; none if it
    names none)."""
    return getattr(get_scenario(scenario), "late_params", ())


def groups(runs: list[RunSpec]) -> list[list[RunSpec]]:
    """``runs`` in groups that differ only in their scenario's ``late_params``, in the order of each group's first
    run; a run that records LEDs or fixes is a group of its own."""
    out: dict[str, list[RunSpec]] = {}
    for run in runs:
        late = late_params(run.scenario)
        if not late or run.record.leds or run.record.fixes:
            out[f"alone {run.run_id}"] = [run]
            continue
        params = {k: v for k, v in run.params.model_dump(mode="json").items() if k not in late}
        key = json.dumps([run.scenario, run.seed, run.duration_s, run.record.model_dump(mode="json"), params],
                         sort_keys=True)
        out.setdefault(key, []).append(run)
    return list(out.values())


class Branches:
    """A group's runs still open in this process (those whose late parameters match the values chosen so far),
    and the outcomes its children handed up."""

    def __init__(self, runs: list[RunSpec], late_params: tuple[str, ...]) -> None:
        self.runs, self.late_params = list(runs), late_params
        self.outcomes: list[Outcome] = []
        self.to_parent: int | None = None
        """The pipe's write end, in a forked child."""
        self.branched_at_s: float | None = None
        """The simulated time this process forked off at (None: the group's first process)."""

    def values(self, name: str) -> list[Any]:
        """The values of ``name`` among the runs still open, in their order."""
        values: list[Any] = []
        for run in self.runs:
            if getattr(run.params, name) not in values:
                values.append(getattr(run.params, name))
        return values

    def split(self, name: str, t_s: float) -> Any:
        """Where ``name`` takes effect: this process's value of it (a child's for each other value first)."""
        values = self.values(name)
        parent = os.getpid()  # (read before the fork: a child asking after it would get init's if the parent died)
        for value in values[1:]:
            read, write = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: this value's runs, its outcomes to the parent
                os.close(read)
                _die_with(parent)
                if self.to_parent is not None:
                    os.close(self.to_parent)
                self._keep(name, value)
                self.outcomes, self.to_parent, self.branched_at_s = [], write, t_s
                return value
            os.close(write)
            self.outcomes.extend(_received(read, pid))
        self._keep(name, values[0])
        return values[0]

    def _keep(self, name: str, value: Any) -> None:
        self.runs = [run for run in self.runs if getattr(run.params, name) == value]

    def finish(self, t_s: float) -> RunSpec:
        """The one run this process completes: every late parameter not split yet (the run ended before it took
        effect) is split now, so each run's result is made from its own parameters."""
        for name in self.late_params:
            if len(self.values(name)) > 1:
                self.split(name, t_s)
        run, = self.runs  # (the group's runs differ in late parameters only: one is left)
        return run


def run_group(runs: list[RunSpec], execute: Callable[[RunSpec], Outcome]) -> list[Outcome]:
    """The outcome of each of ``runs`` (one group of ``groups``), in their order: simulated once up to each
    branch point where the scenario shares starts and a fork is safe, else run by run with ``execute``."""
    late = late_params(runs[0].scenario)
    if len(runs) == 1 or not late or not can_fork():
        return [execute(run) for run in runs]
    branches = Branches(runs, late)
    outcomes: list[Outcome] = []
    try:
        result = get_scenario(runs[0].scenario).run(runs[0], branches=branches)
        result.extra["branched_at_s"] = branches.branched_at_s
        outcomes = [(branches.runs[0], result)]
    except Exception:
        pass  # (its runs have no outcome: they are run alone below, which reports the error as usual)
    finally:
        if branches.to_parent is not None:  # a child never returns into its parent's code
            _hand_up(branches.to_parent, branches.outcomes + outcomes)
    done = {run.run_id: (run, result) for run, result in branches.outcomes + outcomes}
    return [done[run.run_id] if run.run_id in done else execute(run) for run in runs]


def _die_with(parent: int) -> None:
    """Ask the kernel to kill this child when its parent ends (a worker terminated on Ctrl-C), and leave at
    once if that happened already."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)


def _hand_up(write: int, outcomes: list[Outcome]) -> None:
    """Send ``outcomes`` to the parent and end this child without running anything of the parent's."""
    code = 0
    try:
        data = pickle.dumps(outcomes, protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(write, "wb") as pipe:
            pipe.write(data)
    except BaseException:
        code = 1
    os._exit(code)


def _received(read: int, pid: int) -> list[Outcome]:
    """A child's outcomes, once it has ended; none if it failed (its runs are then run alone). Interrupted while
    waiting (Ctrl-C with ``--jobs 1``), it ends the child first: its runs rerun on resume."""
    try:
        with os.fdopen(read, "rb") as pipe:
            data = pipe.read()
    except BaseException:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        raise
    _, status = os.waitpid(pid, 0)
    if status != 0 or not data:
        return []
    try:
        return pickle.loads(data)
    except Exception:
        return []
