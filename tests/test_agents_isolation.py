"""The walls between packages, checked: every module of a package is imported alone in a fresh interpreter
and must load none of what that package promises not to use (DESIGN.md, each package's README).

- agents/: a controller runs on a robot's own computer or behind a bridge, without the simulator: no
  simpy, pymunk or cv2, and nothing of testbed, radio, tracker or runs.
- radio/ and tracker/: models that take positions and time and know nothing of the kernel, the agents or
  the batch runner: no testbed, agents or runs.
"""

import pkgutil
import subprocess
import sys

import pytest

import agents
import radio
import tracker

WALLS = {
    agents: ("simpy", "pymunk", "cv2", "testbed", "radio", "tracker", "runs"),
    radio: ("testbed", "agents", "runs"),
    tracker: ("testbed", "agents", "runs"),
}


def modules(package) -> list[str]:
    return [package.__name__, *sorted(m.name for m in pkgutil.walk_packages(package.__path__, f"{package.__name__}."))]


CASES = [(name, forbidden) for package, forbidden in WALLS.items() for name in modules(package)]


def loaded(module: str, forbidden: tuple[str, ...]) -> list[str]:
    """The forbidden top-level packages that importing ``module`` alone loads."""
    code = (f"import sys, {module}; print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & "
            f"set({forbidden!r}))))")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()


def test_the_walk_finds_every_module():
    names = {name for name, _ in CASES}
    assert {"agents.chain", "agents.bridges.thymio", "agents.position_wire", "radio.neighbours",
            "tracker.service"} <= names


@pytest.mark.parametrize(("module", "forbidden"), CASES, ids=[name for name, _ in CASES])
def test_a_module_loads_nothing_its_package_promises_not_to(module, forbidden):
    assert loaded(module, forbidden) == []


def test_the_broadcast_address_is_the_same_on_both_sides_of_the_wall():
    """Agents and the radio may not import each other, so each names the 802.15.4 broadcast address; the
    kernel hands an agent's destination to the radio unchanged, so they must agree."""
    from agents.api import BROADCAST as AGENT_BROADCAST
    from radio.mac import BROADCAST as RADIO_BROADCAST

    assert AGENT_BROADCAST == RADIO_BROADCAST == 0xFFFF


def test_a_forbidden_import_is_caught(tmp_path, monkeypatch):
    """The check itself: a module that imports what its wall forbids is reported."""
    (tmp_path / "walltest_pkg").mkdir()
    (tmp_path / "walltest_pkg/__init__.py").write_text("import testbed.world\n")
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}:{':'.join(sys.path)}")
    assert loaded("walltest_pkg", WALLS[agents]) == ["pymunk", "simpy", "testbed"]


def test_the_spec_knows_nothing_of_scenarios():
    """runs.spec (experiment files) and runs.scenarios (the registry, which expands them) do not import each
    other in a cycle: the spec is below the scenarios."""
    code = "import sys, runs.spec; print('runs.scenarios' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() \
        == "False"
