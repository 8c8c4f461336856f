"""Scenario registry: the wiring of each case study, looked up by name."""

from __future__ import annotations

import importlib

from runs.scenarios.base import RunResult, Scenario
from runs.spec import SpecError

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


__all__ = ["SCENARIOS", "RunResult", "Scenario", "get_scenario"]
