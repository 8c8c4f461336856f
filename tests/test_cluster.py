"""Dask execution: a LocalCluster gives the bytes of --jobs 1, even when a worker is killed mid-sweep."""

import os
import signal
import threading
import time

import distributed
import pytest

from runs.cluster import DaskRuns
from runs.runner import run_experiment
from runs.spec import load_experiment
from tests.test_cli import AVOID_SHORT, digest, run_cli, write_spec

SWEEP = AVOID_SHORT.replace("replicates = 3", "replicates = 6").replace("duration_s = 15.0", "duration_s = 40.0")


@pytest.fixture(scope="module")
def sweep_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    spec = write_spec(tmp, SWEEP.format(seed=3))
    assert run_cli(spec, "--out", tmp / "ref", "--jobs", "1") == 0
    return spec, tmp / "ref"


def test_local_cluster_gives_the_bytes_of_one_job(sweep_reference, tmp_path):
    spec, reference = sweep_reference
    assert run_cli(spec, "--out", tmp_path / "dask", "--dask-local", "2") == 0
    assert digest(tmp_path / "dask") == digest(reference)


def test_a_raising_run_is_an_error_row_on_the_cluster(tmp_path):
    text = AVOID_SHORT.format(seed=1).replace('"avoid"', '"tests.flaky_scenario:FLAKY"')
    spec = write_spec(tmp_path, text)
    assert run_cli(spec, "--out", tmp_path / "o", "--dask-local", "2") == 0
    import pandas as pd
    assert list(pd.read_csv(tmp_path / "o/runs.csv").status) == ["ok", "error", "ok"]
    assert "replicate 1 always fails" in (tmp_path / "o/logs/0001.log").read_text()


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(sweep_reference, tmp_path):
    spec, reference = sweep_reference
    out = tmp_path / "dask"
    killed: list[int] = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:

        def kill_a_busy_worker() -> None:
            progress = out / ".progress"
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not (progress.exists() and any(progress.glob("*.json"))):
                time.sleep(0.02)
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy:
                pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        try:
            assert run_cli(spec, "--out", out, "--scheduler", cluster.scheduler_address) == 0
        finally:
            killer.join()
    assert killed, "no worker was busy when the first run finished"
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    assert digest(out) == digest(reference)  # every run once, status ok, same bytes


def test_an_unreachable_scheduler_is_a_one_line_error_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("runs.cluster.CONNECT_TIMEOUT_S", 1.0)
    spec = write_spec(tmp_path, AVOID_SHORT.format(seed=1))
    assert run_cli(spec, "--out", tmp_path / "o", "--scheduler", "tcp://127.0.0.1:9") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler" in err
    assert not (tmp_path / "o").exists()
    assert run_cli(spec, "--out", tmp_path / "o", "--dask-local", "2", "--jobs", "2") == 2
    assert "--jobs" in capsys.readouterr().err


def test_an_interrupted_cluster_client_resumes_to_the_same_bytes(sweep_reference, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    spec, reference = sweep_reference
    out = tmp_path / "dask"
    proc = subprocess.Popen([sys.executable, "-m", "runs.cli", "run", str(spec), "--out", str(out),
                             "--dask-local", "2", "--quiet"], cwd=Path(__file__).parents[1])
    try:
        progress = out / ".progress"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if progress.exists() and any(progress.glob("*.json")):
                break
            time.sleep(0.02)
        proc.kill()  # the client dies; its LocalCluster's workers go with it
    finally:
        proc.wait()
    done = len(list((out / ".progress").glob("*.json")))
    assert 0 < done < 6 and not (out / "runs.csv").exists()
    assert run_cli(spec, "--out", out, "--dask-local", "2") == 0
    assert digest(out) == digest(reference)


class KillAHolderAfterTheFirstResult:
    """DaskRuns, but once the first result is in, a worker dies holding finished results not yet gathered."""

    def __init__(self, scheduler: str, client: distributed.Client) -> None:
        self.runs = DaskRuns(scheduler=scheduler)
        self.client = client
        self.killed: list[str] = []

    def __enter__(self):
        self.runs.__enter__()
        return self

    def __exit__(self, *exc):
        self.runs.__exit__(*exc)

    def results(self, todo):
        results = self.runs.results(todo)
        first = next(results)
        yield first

        def finished(dask_scheduler):
            return {str(k): (ts.state, sorted(w.address for w in ts.who_has or ()))
                    for k, ts in dask_scheduler.tasks.items() if str(k).startswith("run-")}

        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            tasks = self.client.run_on_scheduler(finished)
            if len(tasks) == len(todo) and all(state == "memory" for state, _ in tasks.values()):
                break
            time.sleep(0.05)
        waiting = [holders for key, (_, holders) in tasks.items() if not key.startswith(f"run-{first[0].run_id}-")]
        holder = waiting[0][0]
        os.kill(self.client.run(os.getpid, workers=[holder])[holder], signal.SIGKILL)
        self.killed.append(holder)
        yield from results


def test_results_lost_with_their_worker_are_recomputed_while_another_client_is_the_default(sweep_reference,
                                                                                          tmp_path):
    spec_path, reference = sweep_reference
    spec = load_experiment(spec_path)
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        backend = KillAHolderAfterTheFirstResult(cluster.scheduler_address, client)
        summary = run_experiment(spec, out, command=["testbed", "run", spec_path.name], progress=False, backend=backend)
    assert backend.killed and summary.statuses == {"ok": 6}
    assert digest(out) == digest(reference)
