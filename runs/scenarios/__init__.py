"""Scenario registry: the wiring of each case study, looked up by name."""

from __future__ import annotations

import importlib
import itertools

from pydantic import BaseModel, ValidationError

from runs.scenarios.base import RunResult, Scenario
from runs.spec import ExperimentSpec, RunSpec, SpecError, describe, run_seed, sample

SCENARIOS: dict[str, str] = {
    "avoid": "runs.scenarios.avoid:AVOID",
    "range_test": "runs.scenarios.radio_range:RANGE_TEST",
    "lamp": "runs.scenarios.lamp:LAMP",
    "scale": "runs.scenarios.scale:SCALE",
    "autopercep": "runs.scenarios.autopercep:AUTOPERCEP",
    "chain": "runs.scenarios.chain:CHAIN",
    "caging": "runs.scenarios.caging:CAGING",
    "box_transport": "runs.scenarios.box_transport:BOX_TRANSPORT",
    "assist": "runs.scenarios.assist:ASSIST",
    "leader_follower": "runs.scenarios.leader_follower:LEADER_FOLLOWER",
}


def get_scenario(name: str) -> Scenario:
    """A registered name, or ``package.module:ATTRIBUTE`` for a scenario of your own (it must be importable
    wherever runs execute: in worker processes and on cluster workers too)."""
    target = name if ":" in name else SCENARIOS.get(name)
    if target is None:
        raise SpecError("scenario", f"unknown scenario {name!r}; allowed: {', '.join(sorted(SCENARIOS))} "
                        "or module:attribute")
    module, attr = target.split(":", 1)
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise SpecError("scenario", f"cannot import {target!r} ({e})") from None


def expand(spec: ExperimentSpec) -> list[RunSpec]:
    """All runs of an experiment, validated by its scenario, in a fixed order (here, beside the registry:
    ``runs.spec`` knows nothing of scenarios, so the two do not import each other)."""
    scenario = get_scenario(spec.scenario)
    for key, values in spec.grid.items():
        if key in spec.params:
            raise SpecError(f"params.{key}", f"is also swept in [grid]; set grid.{key} (a list) instead")
        if key not in scenario.Params.model_fields:
            raise SpecError(f"grid.{key}", f"not a parameter of {spec.scenario}; allowed: "
                            + ", ".join(scenario.Params.model_fields))
        if not values:
            raise SpecError(f"grid.{key}", "needs at least one value")
    keys = list(spec.grid)
    points = list(itertools.product(*(spec.grid[k] for k in keys)))
    validated: list[BaseModel] = []
    for point in points:
        values = {**spec.params, **dict(zip(keys, point, strict=True))}
        try:
            params = scenario.Params(**values)
        except ValidationError as e:
            raise describe(e, prefix="params", model=scenario.Params) from None
        scenario.check(params)
        validated.append(params)
    runs = [RunSpec(run_id="", index=0, scenario=spec.scenario, replicate=rep, seed=run_seed(spec.seed, rep),
                    duration_s=spec.duration_s, params=params, record=spec.record)
            for params in validated for rep in range(spec.replicates)]
    runs = [RunSpec(**{**r.__dict__, "run_id": f"{i:04d}", "index": i}) for i, r in enumerate(runs)]
    return sample(runs, spec.max_runs) if spec.max_runs else runs


__all__ = ["SCENARIOS", "RunResult", "Scenario", "expand", "get_scenario"]
