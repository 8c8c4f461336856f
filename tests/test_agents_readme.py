"""agents/README.md's worked example, executed: its controller is registered and run in the avoid scenario."""

import re
import sys
from pathlib import Path

import pandas as pd
import pytest

from agents import CONTROLLERS, load_controller
from runs.cli import main

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(markdown: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", markdown.read_text(), re.S)


def test_the_readme_controller_runs_in_the_avoid_scenario(tmp_path, monkeypatch, capsys):
    controller, registration = python_blocks(ROOT / "agents/README.md")
    (tmp_path / "spin_example.py").write_text(controller)  # as if it were agents/spin.py
    monkeypatch.syspath_prepend(str(tmp_path))
    from agents import CONTROLLERS

    namespace = {"CONTROLLERS": CONTROLLERS}
    monkeypatch.setitem(CONTROLLERS, "spin", "")  # undone after the test
    exec(registration.replace("agents.spin", "spin_example"), namespace)
    assert CONTROLLERS["spin"] == "spin_example:SpinAgent"
    out = tmp_path / "spin"
    assert main(["run", str(ROOT / "runs/experiments/avoid.toml"), "--out", str(out), "--runs", "1", "--quiet",
                 "--set", "params.controller=spin", "--set", "duration_s=20"]) == 0
    robots = pd.read_csv(out / "robots.csv")
    assert (pd.read_csv(out / "runs.csv").status == "ok").all() and (robots.distance_m > 0.2).all()
    assert robots.wall_collisions.sum() + robots.robot_collisions.sum() < len(robots) * 5  # it turns away
    sys.modules.pop("spin_example", None)


def test_an_unregistered_controller_is_a_one_line_error(tmp_path, capsys):
    assert main(["run", str(ROOT / "runs/experiments/avoid.toml"), "--out", str(tmp_path / "x"),
                 "--set", "params.controller=nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: params.controller: unknown controller 'nope'; registered: avoid, beacon")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
def test_every_controller_refuses_a_parameter_it_does_not_know(controller):
    """A typo in a controller's params is an error naming it, not a silent default: whether the controller
    takes its parameters as keyword arguments (built through the registry) or in ``AgentInfo.params``."""
    from agents.api import AgentInfo
    from testbed.platforms import EPUCK

    info = AgentInfo(robot_id=0, platform=EPUCK.spec, control_period_s=0.1, params={"folow_m": 1.0})
    with pytest.raises(ValueError, match=r"unknown parameter.*folow_m"):
        try:
            agent = load_controller(controller, folow_m=1.0)
        except TypeError:  # it takes no keyword arguments: its parameters come with reset
            agent = load_controller(controller)
        agent.reset(info)


@pytest.mark.parametrize("controller", ["chain", "deploy_leader", "caging_tail"])
def test_a_controller_names_a_required_parameter_left_out(controller):
    from agents.api import AgentInfo
    from testbed.platforms import EPUCK

    with pytest.raises(ValueError, match="missing parameter"):
        load_controller(controller).reset(AgentInfo(robot_id=0, platform=EPUCK.spec, control_period_s=0.1))


def test_the_lamp_agent_and_the_basestation_share_the_parameters_layout():
    from agents.lamp import LampAgent
    from agents.position_wire import DEFAULT_LAYOUT, PacketLayout
    from runs.scenarios.lamp import LAMP, LampParams

    assert LAMP.packet_layout(LampParams()) == DEFAULT_LAYOUT  # the defaults are seed 002's 1 cm packet
    coarse = LAMP.packet_layout(LampParams(packet_resolution_m=0.02))
    assert coarse.bits == (7, 6) and coarse.size_bytes(10) < DEFAULT_LAYOUT.size_bytes(10)
    agent = LampAgent(layout=coarse.as_dict())
    assert agent.layout == coarse and PacketLayout.of(coarse.as_dict()) == coarse


@pytest.mark.parametrize("controller", ["follower", "deploy_simple"])
def test_a_camera_calibration_with_an_unknown_field_is_refused(controller):
    from agents.api import AgentInfo
    from testbed.platforms import EPUCK

    info = AgentInfo(robot_id=0, platform=EPUCK.spec, control_period_s=0.1, params={"camera": {"hfov": 60.0}})
    with pytest.raises(ValueError, match=f"{controller}: unknown camera parameter.*hfov"):
        load_controller(controller).reset(info)
