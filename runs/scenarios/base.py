"""What a scenario provides to the runner (ARGoS would call these loop functions)."""

from __future__ import annotations

from collections.abc import Callable
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any, Protocol

from pydantic import BaseModel

from agents import load_controller
from testbed.arena import Arena

AGENT_FACTORY: ContextVar[Callable[..., Any]] = ContextVar("agent_factory", default=load_controller)
"""Builds a scenario's agents; live mode swaps in one that returns proxies for remote agents."""


def make_agent(controller: str, **kwargs: Any) -> Any:
    """The agent for one robot: ``controller`` from ``agents.CONTROLLERS`` with its keyword arguments
    (plain data, as they also travel to remote agents as JSON)."""
    return AGENT_FACTORY.get()(controller, **kwargs)


@dataclass
class RunResult:
    status: str
    """``ok``, ``timeout``, ``error`` or ``agent_lost``."""
    metrics: dict[str, Any]
    robots: list[dict[str, Any]]
    trajectories: list[tuple] | None = None
    messages: list[tuple] | None = None
    message_columns: tuple[str, ...] = ()
    sim_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    """Per-run artefacts (e.g. a dataset's images and labels) by path relative to the results folder; written
    by the client like the trajectories, so they come back from cluster workers too."""


class Scenario(Protocol):
    name: str
    Params: type[BaseModel]

    def check(self, params: BaseModel) -> None:
        """Raise ``SpecError`` for parameters that validate alone but cannot run together."""

    def arena(self, params: BaseModel) -> Arena: ...

    def run(self, run: Any) -> RunResult: ...
