"""Ctrl-C on a parallel run: queued runs are cancelled, workers stop, finished runs and their tables are kept,
and rerunning the command resumes to the bytes of an uninterrupted run."""

import contextlib
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["run", str(ROOT / "runs/experiments/avoid.toml"), "--quiet", "--set", "replicates=8",
        "--set", "duration_s=40"]


def start_testbed(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "runs.cli", *args], cwd=ROOT, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kwargs)


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> Path:
    """The experiment run without interruption: what an interrupted and resumed one must equal."""
    out = tmp_path_factory.mktemp("whole") / "whole"
    assert start_testbed(*ARGS, "--out", str(out), "--jobs", "2").wait(timeout=300) == 0
    return out


def interrupted_after_a_run(out: Path, send) -> subprocess.Popen:
    """A two-job run into ``out``, and ``send(pid)`` once its first run is checkpointed."""
    proc = start_testbed(*ARGS, "--out", str(out), "--jobs", "2")
    deadline = time.monotonic() + 240
    while not list((out / ".progress").glob("*.json")) if (out / ".progress").exists() else True:
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        time.sleep(0.05)
    send(proc.pid)
    return proc


def gone(pgid: int) -> bool:
    """Whether the process group is empty within 5 s: no worker outlived the parent."""
    for _ in range(100):
        if not group_alive(pgid):
            return True
        time.sleep(0.05)
    return False


def test_sigint_to_a_two_job_run_keeps_what_finished_and_resumes_to_the_same_bytes(tmp_path, whole):
    cut = tmp_path / "cut"
    proc = interrupted_after_a_run(cut, lambda pid: os.killpg(pid, signal.SIGINT))  # a terminal's Ctrl-C
    assert proc.wait(timeout=60) == 130
    kept = sorted(p.stem for p in (cut / ".progress").glob("*.json"))
    assert 1 <= len(kept) < 8, kept  # queued runs were cancelled, not run and thrown away
    err = proc.stderr.read().strip()
    assert len(err.splitlines()) == 1 and "runs finished and kept" in err and "resume" in err, err
    assert gone(proc.pid)
    rows = (cut / "runs.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == kept  # the tables of what finished, in run order
    assert not list(cut.rglob(".*.tmp"))
    resumed = start_testbed(*ARGS, "--out", str(cut), "--jobs", "2")
    assert resumed.wait(timeout=300) == 0
    assert digest(cut) == digest(whole)


def test_sigterm_to_the_parent_alone_stops_its_workers_and_keeps_what_finished(tmp_path, whole):
    """``kill PID`` (and a batch scheduler's time limit) sends SIGTERM to the parent only: it keeps the finished
    runs and stops its workers as Ctrl-C does, where SIGTERM's default left them running without it."""
    cut = tmp_path / "cut"
    proc = interrupted_after_a_run(cut, lambda pid: os.kill(pid, signal.SIGTERM))
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM
    assert "runs finished and kept" in proc.stderr.read()
    assert gone(proc.pid)
    assert start_testbed(*ARGS, "--out", str(cut), "--jobs", "2").wait(timeout=300) == 0
    assert digest(cut) == digest(whole)


@pytest.mark.parametrize("jobs", ["1"])
def test_sigint_in_process_keeps_finished_runs(tmp_path, jobs):
    out = tmp_path / "one"
    proc = start_testbed(*ARGS, "--out", str(out), "--jobs", jobs)
    deadline = time.monotonic() + 240
    while not list((out / ".progress").glob("*.json")) if (out / ".progress").exists() else True:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    assert (out / "runs.csv").read_text().count("\n") >= 2


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_second_interrupt_while_finished_runs_are_kept_exits_at_once(name):
    """The keeping (checkpoints, tables) runs under ``exit_on_second_interrupt``: a SIGINT there leaves with
    130 at once, where it used to hang the parent on blocked workers for good; a SIGTERM with 143, after the
    same killing of the workers (before, it fell to the first handler, which leaves without killing them)."""
    script = ("import os, signal, time\n"
              "from runs.runner import exit_on_second_interrupt\n"
              "with exit_on_second_interrupt(lambda: print('workers killed', flush=True)):\n"
              f"    os.kill(os.getpid(), signal.{name})\n"
              "    time.sleep(30)\n")
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, timeout=20, capture_output=True, text=True)
    assert done.returncode == 128 + getattr(signal, name) and done.stdout == "workers killed\n"
    assert time.monotonic() - start < 15


def test_two_quick_sigints_to_a_two_job_run_end_it_and_leave_a_resumable_folder(tmp_path):
    out = tmp_path / "twice"
    proc = start_testbed(*ARGS, "--out", str(out), "--jobs", "2")
    deadline = time.monotonic() + 240
    while not list((out / ".progress").glob("*.json")) if (out / ".progress").exists() else True:
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.02)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)
    # 130 from the process, or death by the signal itself when it lands while the interpreter shuts down (a
    # shell shows both as 130); never a hang
    assert proc.wait(timeout=60) in (130, -signal.SIGINT)
    for _ in range(100):
        if not group_alive(proc.pid):
            break
        time.sleep(0.05)
    assert not group_alive(proc.pid)
    assert not list(out.rglob(".*.tmp"))
    assert start_testbed(*ARGS, "--out", str(out), "--jobs", "2").wait(timeout=300) == 0


def test_a_process_ending_mid_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    """What the second Ctrl-C does before ``os._exit``: the write under way loses its temporary file, and
    the file it was replacing keeps its previous content (here the exit is stood in for by an exception
    raised where the interrupt landed, between the temporary's fsync and its rename)."""
    from runs import results

    target = tmp_path / "runs.csv"
    results.atomic_write(target, b"old\n")
    real_replace = results.os.replace

    def interrupted(src, dst):
        assert src in results.IN_FLIGHT and Path(src).exists()
        results.discard_in_flight()
        assert not Path(src).exists()
        raise KeyboardInterrupt
    monkeypatch.setattr(results.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        results.atomic_write(target, b"new\n")
    monkeypatch.setattr(results.os, "replace", real_replace)
    assert target.read_bytes() == b"old\n" and not list(tmp_path.glob(".*.tmp")) and not results.IN_FLIGHT
