"""Experiment specs: a TOML file that expands to runs (a parameter grid times replicates).

Validation is pydantic; every error is reported as one line naming the field
and what is allowed, before anything is written.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator


class SpecError(ValueError):
    """Bad input: ``field`` names what is wrong, the message says what is allowed."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        """pydantic reads ``true`` as 1 for an int; in an experiment file that is a typo, not a number."""
        if isinstance(value, bool) and info.field_name in cls.model_fields:
            annotation = cls.model_fields[info.field_name].annotation
            if annotation in (int, float, int | None, float | None):
                raise ValueError(f"expected a number, got {str(value).lower()}")
        return value


class RecordSpec(Strict):
    trajectories: bool = True
    """Write trajectories/<run>.csv.gz."""
    trajectory_rate_hz: float = Field(10.0, gt=0, le=1000)
    messages: bool = False
    """Write messages/<run>.csv.gz (every radio frame's fate) where the scenario has a radio."""
    leds: bool | None = None
    """Write leds/<run>.csv.gz: each robot's LED state (1: any LED on) at ``trajectory_rate_hz`` (None: off)."""
    fixes: bool | None = None
    """Write fixes/<run>.csv.gz: every tracker frame's fixes, where the scenario has a tracker (None: off)."""


class ExperimentSpec(Strict):
    name: str = "experiment"
    scenario: str
    seed: int = Field(0, ge=0, lt=2**63)
    replicates: int = Field(1, ge=1)
    duration_s: float = Field(gt=0)
    params: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    """Parameters to sweep: every combination is run ``replicates`` times."""
    max_runs: int | None = Field(None, ge=1)
    """Run only N runs, spread over the grid (``--runs N``, see ``sample``)."""
    record: RecordSpec = Field(default_factory=RecordSpec)


@dataclass(frozen=True)
class RunSpec:
    """One run, fully resolved: everything a worker needs."""

    run_id: str
    index: int
    scenario: str
    replicate: int
    seed: int
    duration_s: float
    params: BaseModel
    record: RecordSpec


def run_seed(root_seed: int, replicate: int) -> int:
    """The seed of replicate ``replicate``.

    It depends on the replicate only, not on the grid point, so every
    parameter setting sees the same placements and noise draws (common random
    numbers): a paired comparison, e.g. direct against relayed dissemination.
    """
    state = np.random.SeedSequence(root_seed, spawn_key=(replicate,)).generate_state(2, np.uint32)
    return int(state[0]) << 31 | int(state[1]) >> 1


def describe(error: ValidationError, prefix: str = "", model: type[BaseModel] | None = None) -> SpecError:
    """The first pydantic error as a one-line ``SpecError``."""
    first = error.errors()[0]
    field = ".".join(str(p) for p in (prefix, *first["loc"]) if p != "")
    if first["type"] == "extra_forbidden" and model is not None:
        target = model
        for part in first["loc"][:-1]:
            annotation = target.model_fields[part].annotation if part in target.model_fields else None
            if isinstance(annotation, type) and issubclass(annotation, BaseModel):
                target = annotation
        allowed = ", ".join(target.model_fields)
        return SpecError(field, f"unknown key; allowed: {allowed}")
    message = first["msg"].removeprefix("Value error, ")
    if first["type"] == "missing":
        message = "required field is missing"
    return SpecError(field or "experiment", message)


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, booleans, lists, quoted strings), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(raw: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key=value`` overrides; dotted keys reach into tables (``params.robots=5``)."""
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SpecError("--set", f"expected key=value, got {item!r}")
        *tables, leaf = key.strip().split(".")
        node = raw
        for table in tables:
            node = node.setdefault(table, {})
            if not isinstance(node, dict):
                raise SpecError(key, "is not a table")
        node[leaf] = parse_value(value.strip())
    return raw


def load_experiment(path: Path, overrides: list[str] = (), seed: int | None = None,
                    max_runs: int | None = None) -> ExperimentSpec:
    try:
        raw = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise SpecError("experiment", f"no such file: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError("experiment", f"invalid TOML: {e}") from None
    raw = apply_overrides(raw, list(overrides))
    if seed is not None:
        raw["seed"] = seed
    if max_runs is not None:
        raw["max_runs"] = max_runs
    try:
        return ExperimentSpec(**raw)
    except ValidationError as e:
        raise describe(e, model=ExperimentSpec) from None


def sample(runs: list[RunSpec], count: int) -> list[RunSpec]:
    """``count`` runs spread over the grid: replicate 0 of every grid point first, then replicate 1, and so
    on. Run ids stay those of the whole experiment, and a larger count keeps every run of a smaller one,
    so a folder made with ``--runs 8`` grows with ``--runs 40`` or without ``--runs``."""
    order = sorted(range(len(runs)), key=lambda i: (runs[i].replicate, i))
    return [runs[i] for i in sorted(order[:count])]
