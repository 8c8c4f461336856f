"""What a scenario provides to the runner (ARGoS would call these loop functions)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any, Protocol

from pydantic import BaseModel

from agents import load_controller
from radio.config import RadioConfig, read_radio_file
from radio.network import RadioNetwork
from radio.profiles import profile_values
from runs.spec import SpecError
from testbed.arena import Arena

AGENT_FACTORY: ContextVar[Callable[..., Any]] = ContextVar("agent_factory", default=load_controller)
"""Builds a scenario's agents; live mode swaps in one that returns proxies for remote agents."""


@contextlib.contextmanager
def in_process_agents() -> Iterator[None]:
    """Agents built inside this block are in-process, live mode or not: for simulations a scenario runs for
    its own ends (seed 000's training chains), whose robots are not the run's and have no remote agents."""
    token = AGENT_FACTORY.set(load_controller)
    try:
        yield
    finally:
        AGENT_FACTORY.reset(token)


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


def attach_radio(world: Any, config: RadioConfig, record: bool = False, mac_loop: str = "processes") -> RadioNetwork:
    """A radio network (``radio.network.RadioNetwork``) for ``world``, every robot on it at the config's
    antenna height: the one way scenarios wire a radio (ns-3's helper). ``record``: log every frame's fate;
    ``mac_loop``: how the MACs run (``radio.network.MAC_LOOPS``)."""
    network = RadioNetwork(world.env, config, world.streams.get, record=record, mac_loop=mac_loop)
    world.attach_radio(network, config.antenna_height_m)
    return network


def radio_over_profile(data, default_profile: str):
    """``data["radio"]`` (a table of overrides) laid over ``data["radio_file"]`` (if any) laid over the named
    profile, so the radio that runs is what ``runs.csv`` shows; a bad profile or file is left for the
    scenario's ``check`` to report, as one line."""
    if not isinstance(data, dict) or isinstance(data.get("radio"), RadioConfig):
        return data
    try:
        values = profile_values(str(data.get("radio_profile", default_profile)))
        if data.get("radio_file"):
            values.update(read_radio_file(data["radio_file"]))
    except (OSError, ValueError):
        return data
    return {**data, "radio": {**values, **(data.get("radio") or {})}}


def check_profiles(*fields: tuple[str, str]) -> None:
    """Each (field, profile name) loads, or a one-line error naming the field."""
    for key, name in fields:
        try:
            profile_values(name)
        except (OSError, ValueError) as e:
            raise SpecError(key, str(e)) from None
