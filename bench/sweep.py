"""Local processes against a Dask LocalCluster: runs per second and overhead per run, same sweep.

The sweep is ``runs/experiments/lamp_small.toml`` (``--runs`` of its runs,
analytic tracker), run through ``run_experiment`` exactly as ``testbed run``
does: in this process (``--jobs 1``, the reference compute time), in
``--workers`` spawned local processes, and on a Dask LocalCluster of
``--workers`` single-threaded worker processes. The three folders are also
compared byte for byte.

overhead per run = (workers x wall - serial wall) / runs: the worker time a run
costs beyond computing it (start-up, pickling, result transfer, idle tails).
Cluster start-up is included in the Dask wall time and also timed alone.

Usage: python bench/sweep.py [--runs 16] [--workers 2] [--experiment FILE]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from runs.cluster import DaskRuns  # noqa: E402
from runs.runner import LocalRuns, run_experiment  # noqa: E402
from runs.spec import load_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(folder)).encode() + p.read_bytes())
    return h.hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--experiment", default=str(ROOT / "runs/experiments/lamp_small.toml"))
    args = parser.parse_args()
    spec = load_experiment(Path(args.experiment), max_runs=args.runs)
    start = time.perf_counter()
    with DaskRuns(local_workers=args.workers):
        pass
    startup_s = time.perf_counter() - start
    walls, digests = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, backend in (("serial", LocalRuns(1, share_starts=False)),  # (Dask runs each run alone too)
                              ("local", LocalRuns(args.workers, share_starts=False)),
                              ("dask", DaskRuns(local_workers=args.workers))):
            out = Path(tmp) / name
            summary = run_experiment(spec, out, progress=False, backend=backend)
            walls[name], digests[name] = summary.wall_s, digest(out)
            print(f"{name:>6}: {summary.ran} runs in {summary.wall_s:6.2f} s wall "
                  f"({summary.ran / summary.wall_s:.2f} runs/s)")
    runs, serial = spec_runs(spec), walls["serial"]
    overhead = {k: (args.workers * walls[k] - serial) / runs * 1000 for k in ("local", "dask")}
    same = digests["serial"] == digests["local"] == digests["dask"]
    print(f"dask LocalCluster start-up alone: {startup_s:.2f} s")
    print(f"overhead per run: local {overhead['local']:.0f} ms, dask {overhead['dask']:.0f} ms "
          f"(dask without start-up {(args.workers * (walls['dask'] - startup_s) - serial) / runs * 1000:.0f} ms)")
    print(f"dask / local wall ratio: {walls['dask'] / walls['local']:.2f}; folders byte-identical: {same}")
    print(f"runs={runs} workers={args.workers} serial_runs_per_s={runs / serial:.2f} "
          f"local_runs_per_s={runs / walls['local']:.2f} dask_runs_per_s={runs / walls['dask']:.2f} "
          f"local_overhead_ms={overhead['local']:.0f} dask_overhead_ms={overhead['dask']:.0f} "
          f"dask_startup_s={startup_s:.2f} identical={same}")


def spec_runs(spec) -> int:
    from runs.scenarios import expand
    return len(expand(spec))


if __name__ == "__main__":
    main()
