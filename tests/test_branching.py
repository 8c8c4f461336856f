"""Runs that share their start (runs.branching): each run's outcome is its outcome alone, byte for byte."""

import dataclasses
import hashlib
import multiprocessing
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from runs import branching
from runs.cli import main
from runs.runner import execute
from runs.scenarios import expand
from runs.spec import load_experiment

ROOT = Path(__file__).resolve().parents[1]

LAMP = """
name = "lamp_branches"
scenario = "{scenario}"
seed = 2002
replicates = {replicates}
duration_s = {duration_s}
[params]
random_phase_s = 5.0
phase_timeout_s = {timeout_s}
[grid]
first = ["triangle", "circle"]
second = ["triangle", "circle"]
[record]
trajectories = true
trajectory_rate_hz = 2.0
messages = true
"""


def lamp_runs(tmp_path, scenario="lamp", replicates=1, duration_s=300.0, timeout_s=90.0):
    path = tmp_path / "lamp.toml"
    path.write_text(LAMP.format(scenario=scenario, replicates=replicates, duration_s=duration_s, timeout_s=timeout_s))
    return expand(load_experiment(path))


def outcome_bytes(result) -> bytes:
    """Everything a run's result puts into a results folder (NaN equals NaN as bytes)."""
    return pickle.dumps((result.status, result.metrics, result.robots, result.trajectories, result.messages,
                         result.sim_time_s, result.files))


def shared_and_alone(runs):
    """In a fresh, single-threaded process (where a fork is safe): each run's outcome from ``run_group``, the time
    its process branched off at, and whether it equals the run's outcome alone."""
    assert branching.can_fork()
    out = []
    for run, result in branching.run_group(runs, execute):
        _, alone = execute(run)
        out.append((run.run_id, result.status, result.extra.get("branched_at_s"),
                    outcome_bytes(result) == outcome_bytes(alone)))
    return out


def in_spawned_process(runs):
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(shared_and_alone, (runs,))


def test_groups_are_the_runs_that_differ_only_in_late_parameters(tmp_path):
    runs = lamp_runs(tmp_path, replicates=2)
    groups = branching.groups(runs)
    assert sorted(len(g) for g in groups) == [4, 4]
    for group in groups:
        assert len({r.replicate for r in group}) == 1
        assert {(r.params.first, r.params.second) for r in group} == {
            (a, b) for a in ("triangle", "circle") for b in ("triangle", "circle")}
    watched = [dataclasses.replace(r, record=r.record.model_copy(update={"leds": True})) for r in runs]
    assert [len(g) for g in branching.groups(watched)] == [1] * 8  # runs.watch keys files by run
    avoid = expand(load_experiment(ROOT / "runs/experiments/avoid.toml", ["replicates=2"]))
    assert [len(g) for g in branching.groups(avoid)] == [1] * len(avoid)  # no late parameters


def test_a_group_sharing_its_start_gives_each_run_its_outcome_alone(tmp_path):
    """Phase 1 starts at 5 s (``first`` splits the group), phase 2 when the first configuration is complete
    (``second`` splits each half); trajectories and the radio's message log are compared too."""
    runs = lamp_runs(tmp_path)
    out = in_spawned_process(runs)
    assert [run_id for run_id, *_ in out] == [r.run_id for r in runs]
    assert all(equal for *_, equal in out), out
    assert {status for _, status, _, _ in out} == {"ok"}
    times = sorted(t for _, _, t, _ in out if t is not None)
    assert len(times) == 3 and times[0] == pytest.approx(5.0) and times[1] > 5.0  # one child per other value
    assert sum(t is None for _, _, t, _ in out) == 1  # the group's own process made the first run


def test_runs_that_end_before_a_parameter_takes_effect_split_at_their_end(tmp_path):
    """A phase 1 timeout (``second`` never read) and a run shorter than the random phase (neither read):
    the group splits where the runs end, so each result is made from its own parameters."""
    timeout = in_spawned_process(lamp_runs(tmp_path, timeout_s=2.0))
    assert all(equal for *_, equal in timeout) and {s for _, s, _, _ in timeout} == {"timeout"}
    assert sorted(t for _, _, t, _ in timeout if t is not None)[1:] == [pytest.approx(7.1)] * 2
    short = in_spawned_process(lamp_runs(tmp_path, duration_s=3.0))
    assert all(equal for *_, equal in short)
    assert [t for _, _, t, _ in short if t is not None] == [3.0] * 3


def test_a_branch_that_fails_leaves_its_run_to_run_alone_and_report_the_error(tmp_path):
    out = in_spawned_process(lamp_runs(tmp_path, scenario="tests.branching_scenario:FAILING_LAMP", timeout_s=2.0))
    by_second = {}
    for (run_id, status, _, equal), run in zip(out, lamp_runs(tmp_path, timeout_s=2.0), strict=True):
        assert equal, run_id
        by_second.setdefault(run.params.second, set()).add(status)
    assert by_second == {"triangle": {"error"}, "circle": {"timeout"}}  # (phase 1 times out at 2 s)


def running(which, zombies: bool = False) -> bool:
    """Whether a process that ``which(fields of /proc/PID/stat)`` picks is running; a zombie (killed, not yet
    reaped by an init that may never reap it) counts only with ``zombies``."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            pid = stat.parent.name
        except (OSError, IndexError):
            continue
        if which([pid, "", *fields]) and (zombies or fields[0] != "Z"):
            return True
    return False


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def alone(tmp_path_factory) -> tuple[Path, Path]:
    """The small lamp experiment (two replicates of the four combinations) with every run from its start."""
    tmp = tmp_path_factory.mktemp("alone")
    spec = tmp / "lamp.toml"
    spec.write_text(LAMP.format(scenario="lamp", replicates=2, duration_s=300.0, timeout_s=90.0))
    assert main(["run", str(spec), "--out", str(tmp / "alone"), "--jobs", "2", "--quiet", "--no-shared-starts"]) == 0
    return spec, tmp / "alone"


def test_sharing_starts_gives_the_folder_of_runs_alone(alone, tmp_path):
    """In two spawned workers, and with ``--jobs 1`` in the command's own process (a fresh one: this test
    process may hold other tests' threads, and would run each run alone)."""
    spec, folder = alone
    assert main(["run", str(spec), "--out", str(tmp_path / "shared"), "--jobs", "2", "--quiet"]) == 0
    assert digest(tmp_path / "shared") == digest(folder)
    args = ["run", str(spec), "--out", str(tmp_path / "one"), "--jobs", "1", "--quiet"]
    assert subprocess.run([sys.executable, "-m", "runs.cli", *args], cwd=ROOT).returncode == 0
    assert digest(tmp_path / "one") == digest(folder)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sigint_while_groups_share_their_starts_leaves_no_process_and_resumes_to_the_same_bytes(alone, tmp_path,
                                                                                                 jobs):
    """The forked branches die with their worker (PR_SET_PDEATHSIG), or, in the command's own process, are ended
    and reaped by it: nothing outlives the interrupt, not even a zombie."""
    spec, folder = alone
    out = tmp_path / "cut"
    args = [sys.executable, "-m", "runs.cli", "run", str(spec), "--out", str(out), "--jobs", jobs, "--quiet"]
    proc = subprocess.Popen(args, cwd=ROOT, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 240
    while not (out / ".progress").exists() or not list((out / ".progress").glob("*.json")):
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    for _ in range(100):
        if not running(lambda stat: stat[4] == str(proc.pid), zombies=jobs == "1"):  # (field 5: the group)
            break
        time.sleep(0.05)
    else:
        pytest.fail("a process of the interrupted run outlived it")
    assert subprocess.run(args, cwd=ROOT).returncode == 0
    assert digest(out) == digest(folder)


def test_a_forked_branch_dies_with_its_parent():
    """A worker terminated on Ctrl-C takes its forked branches with it, at once, whatever they were doing."""
    code = ("import os, sys, time; from runs import branching\n"
            "parent = os.getpid(); pid = os.fork()\n"
            "if pid == 0:\n    branching._die_with(parent); time.sleep(60); os._exit(0)\n"
            "print(pid, flush=True); time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    time.sleep(0.2)  # (the child has asked the kernel by now)
    proc.kill()
    proc.wait()
    for _ in range(40):
        if not running(lambda stat: stat[0] == str(child)):
            return
        time.sleep(0.05)
    pytest.fail("the forked child outlived its parent")
