"""The results folder: atomic, deterministic CSV, gzip, JSON and TOML writers.

Every file is written to a temporary name in its folder and renamed into
place, so a reader (or an interrupted run) never sees half a file. Numbers
are formatted explicitly and gzip headers carry no timestamp or name, so the
same results give the same bytes.
"""

from __future__ import annotations

import contextlib
import csv
import gzip
import io
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import tomli_w

_UMASK = os.umask(0)
os.umask(_UMASK)


IN_FLIGHT: set[str] = set()
"""Temporary files ``atomic_write`` is writing now, so a process that must end at once (a second Ctrl-C:
``runs.runner``) can remove them first (``discard_in_flight``) instead of leaving them behind."""


def atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    IN_FLIGHT.add(tmp)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp's 0600 would surprise whoever shares the folder
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        IN_FLIGHT.discard(tmp)


def discard_in_flight() -> None:
    """Remove the temporary files of writes still under way (their targets keep their previous content)."""
    for tmp in list(IN_FLIGHT):
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def write_bytes(path: Path, data: bytes) -> None:
    """A per-run artefact (an image, a labels file), atomically."""
    atomic_write(path, data)


def format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return format(value, ".10g")
    if value is None:
        return ""
    if isinstance(value, list | tuple | dict):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def csv_bytes(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> bytes:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([format_value(v) for v in row])
    return buf.getvalue().encode()


def write_csv(path: Path, columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    atomic_write(path, csv_bytes(columns, rows))


def csv_gz_bytes(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> bytes:
    """A gzipped CSV, the same bytes for the same rows (no timestamp in the header)."""
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0) as gz:
        gz.write(csv_bytes(columns, rows))
    return buf.getvalue()


def write_csv_gz(path: Path, columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    atomic_write(path, csv_gz_bytes(columns, rows))


def write_json(path: Path, obj: Any, sort_keys: bool = True) -> None:
    atomic_write(path, (json.dumps(obj, indent=2, sort_keys=sort_keys) + "\n").encode())


def write_toml(path: Path, obj: dict[str, Any]) -> None:
    atomic_write(path, tomli_w.dumps(obj).encode())


def flatten(row: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables become dotted columns (``radio.path_loss_exponent``)."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def dict_rows(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """Columns in first-seen order across all rows; missing cells are empty."""
    columns: list[str] = []
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    return columns, [[row.get(c) for c in columns] for row in rows]


def git_commit() -> tuple[str, bool]:
    """The source tree's commit and whether it has uncommitted changes."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip() != ""
        return commit, dirty
    except (OSError, subprocess.SubprocessError):
        return "unknown", False


def manifest(root_seed: int, command: list[str]) -> dict[str, Any]:
    """What produced a results folder. No wall-clock times: the folder must be reproducible to the byte."""
    packages = {}
    for name in ("testbed", "numpy", "simpy", "pymunk", "pydantic", "opencv-python-headless", "eclipse-zenoh"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            packages[name] = metadata.version(name)
    commit, dirty = git_commit()
    return {"python": sys.version.split()[0], "packages": packages, "git_commit": commit, "git_dirty": dirty,
            "root_seed": root_seed, "command": command}


def read_results(folder: str | Path) -> tuple[Any, Any]:
    """``runs.csv`` and ``robots.csv`` of a results folder as pandas frames, for code that reads them.

    ``runs`` has every parameter: ``runs.csv``'s columns, then those of ``params.csv`` it leaves out (the
    scenario's defaults, the same in every run), so an analysis can select on ``scheme`` whether or not an
    experiment swept it. ``run_id`` is the string files are named by (``0000``:
    ``trajectories/0000.csv.gz``), where ``pd.read_csv`` alone reads the integer 0."""
    import pandas as pd

    folder = Path(folder)
    runs, robots = (pd.read_csv(folder / f"{name}.csv", dtype={"run_id": str}) for name in ("runs", "robots"))
    if (folder / "params.csv").exists():
        params = pd.read_csv(folder / "params.csv", dtype={"run_id": str})
        runs = runs.merge(params[["run_id", *(c for c in params if c not in runs)]], on="run_id", how="left")
    return runs, robots
