"""Runs on a Dask cluster (``dask.distributed``): the runner's ``execute``, one task per run.

Workers send each run's ``(RunSpec, RunResult)`` back, trajectories and message
logs included, and the client writes them exactly as local execution does; so
workers need the package installed (the same version), not a shared
filesystem, and the folder is byte-identical to ``--jobs 1``.

Faults: when a worker dies, the scheduler reruns its tasks on other workers (a
run is deterministic, so a rerun gives the same bytes). A task whose workers
keep dying is given up after ``distributed.scheduler.allowed-failures`` deaths
(default 3) and recorded as ``error``, like a run that raises; the sweep goes
on. The client checkpoints each result as it arrives, so an interrupted client
resumes like local execution.
"""

from __future__ import annotations

import logging
import traceback
import uuid
from collections.abc import Iterator
from typing import Any

from runs.scenarios import RunResult
from runs.spec import RunSpec, SpecError

CONNECT_TIMEOUT_S = 10.0


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise SpecError("--scheduler", "needs dask.distributed; install it with pip install 'testbed[dask]'") from None
    return distributed


class DaskRuns:
    """A client on a running scheduler (``scheduler``) or on a LocalCluster of ``local_workers`` processes."""

    def __init__(self, scheduler: str | None = None, local_workers: int | None = None) -> None:
        if (scheduler is None) == (local_workers is None):
            raise ValueError("give exactly one of scheduler and local_workers")
        if local_workers is not None and local_workers < 1:
            raise SpecError("--dask-local", "must be at least 1 worker")
        self.scheduler = scheduler
        self.local_workers = local_workers
        self.cluster: Any = None
        self.client: Any = None

    def __enter__(self) -> DaskRuns:
        distributed = _distributed()
        if self.local_workers is not None:
            # one single-threaded worker process per core: a run is pure Python holding the GIL
            self.cluster = distributed.LocalCluster(n_workers=self.local_workers, threads_per_worker=1,
                                                    processes=True, dashboard_address=None,
                                                    silence_logs=logging.ERROR)
            self.client = distributed.Client(self.cluster)
        else:
            try:
                self.client = distributed.Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as e:
                raise SpecError("--scheduler", f"cannot reach a Dask scheduler at {self.scheduler} ({e})") from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def finished(self) -> list[tuple[RunSpec, RunResult]]:
        """After an interrupt: nothing held back (each result is handed over as it arrives)."""
        return []

    def stop(self) -> None:
        """Nothing to do at once: closing the client on leaving releases the queued runs."""

    def results(self, todo: list[RunSpec]) -> Iterator[tuple[RunSpec, RunResult]]:
        """Results in completion order; the runner assembles the tables in run order."""
        from runs.runner import execute

        distributed = _distributed()
        token = uuid.uuid4().hex[:8]
        futures = self.client.map(execute, todo, key=[f"run-{r.run_id}-{token}" for r in todo], pure=False)
        run_of = {f.key: r for f, r in zip(futures, todo, strict=True)}
        # as_completed watches futures on the default client's event loop unless told; when another client
        # in this process is the default (a notebook's, a test's), a result lost with its worker was then
        # awaited on two loops and failed ("bound to a different event loop") instead of being recomputed
        for future in distributed.as_completed(futures, loop=self.client.loop):
            try:
                yield future.result()
            except Exception:  # the task itself failed: workers kept dying, or the result did not deserialize
                yield run_of[future.key], RunResult(status="error", metrics={}, robots=[],
                                                    extra={"traceback": traceback.format_exc()})
            future.release()
