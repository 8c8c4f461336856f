"""Robot controllers. Nothing here may import the simulator (simpy, pymunk, cv2).

``CONTROLLERS`` maps a controller's name to "module:Class", resolved lazily so
that importing one controller never imports another.
"""

from __future__ import annotations

import importlib

CONTROLLERS: dict[str, str] = {
    "avoid": "agents.avoid:AvoidAgent",
    "beacon": "agents.beacon:BeaconAgent",
    "lamp": "agents.lamp:LampAgent",
    "random_walk": "agents.random_walk:RandomWalkAgent",
    "circle": "agents.circle:CircleAgent",
    "follower": "agents.follower:FollowerAgent",
    "chain": "agents.chain:ChainAgent",
    "chain_tail": "agents.chain_tail:ChainTailAgent",
    "caging_head": "agents.caging:CagingHeadAgent",
    "caging_follower": "agents.caging:CagingFollowerAgent",
    "caging_tail": "agents.caging:CagingTailAgent",
    "box_pusher": "agents.box_pusher:BoxPusherAgent",
    "deploy_leader": "agents.deploy_leader:DeployLeaderAgent",
    "deploy_simple": "agents.deploy_simple:DeploySimpleAgent",
}


POPULATIONS: dict[str, str] = {
    "random_walk": "agents.random_walk:RandomWalkPopulation",
}
"""Controllers in the population form (``agents.api.PopulationAgent``: one call steps every robot of a kind),
by the name of the per-robot controller they are equal to."""


def load_controller(name: str, **kwargs):
    """Instantiate the controller registered as ``name``."""
    return _load(CONTROLLERS, "controller", name, kwargs)


def load_population(name: str, **kwargs):
    """Instantiate the population controller registered as ``name``."""
    return _load(POPULATIONS, "population controller", name, kwargs)


def _load(registry: dict[str, str], kind: str, name: str, kwargs: dict):
    try:
        target = registry[name]
    except KeyError:
        raise ValueError(f"unknown {kind} {name!r}; known: {', '.join(sorted(registry))}") from None
    module_name, class_name = target.split(":")
    return getattr(importlib.import_module(module_name), class_name)(**kwargs)
