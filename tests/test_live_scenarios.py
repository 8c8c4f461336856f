"""Every seed scenario's controllers as zenoh processes: ``testbed live`` (spawned agents, lockstep) gives the
bytes ``testbed run`` gives, images and all. Real zenoh sessions on loopback."""

import hashlib
from pathlib import Path

import pytest

from runs.cli import main
from tests.test_live import PATIENT_DEADLINE_S, free_port

ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = [  # (experiment, --set overrides for a short run)
    ("leader_follower.toml", ["duration_s=4", "params.warmup_s=1"]),  # onboard camera images on the wire
    ("chain_estimate.toml", ["duration_s=3", "params.epochs=3", "params.training_steps=20"]),  # neighbours
    ("caging.toml", ["duration_s=3", "params.chain.epochs=3", "params.chain.training_steps=20"]),
    ("box_a.toml", ["duration_s=3"]),  # column-camera images and Observer packets over the radio
    ("autopercep.toml", ["duration_s=0.5"]),  # no controllers: the paper's MoCap loop function drives the cars
    ("assist.toml", ["duration_s=40"]),  # laser, fiducials, CMUcam-like images; loop functions read report()
    ("scale.toml", ["duration_s=2", "params.interface=per_robot", "grid.robots=[10]"]),
]


def digests(folder: Path) -> dict[str, str]:
    names = ["runs.csv", "params.csv", "robots.csv"] + [str(p.relative_to(folder)) for p in
                                                        sorted(folder.glob("trajectories/*.csv.gz"))]
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in names}


@pytest.mark.parametrize("experiment, sets", SCENARIOS, ids=[e for e, _ in SCENARIOS])
def test_live_with_spawned_agents_gives_the_bytes_of_testbed_run(tmp_path, experiment, sets):
    overrides = [x for item in sets for x in ("--set", item)]
    spec = str(ROOT / "runs/experiments" / experiment)
    assert main(["run", spec, "--out", str(tmp_path / "inproc"), "--quiet", "--runs", "1", *overrides]) == 0
    assert main(["live", spec, "--out", str(tmp_path / "live"), "--listen", f"tcp/127.0.0.1:{free_port()}",
                 "--deadline-s", str(PATIENT_DEADLINE_S), *overrides]) == 0
    assert digests(tmp_path / "live") == digests(tmp_path / "inproc")


def test_live_refuses_the_population_interface_in_one_line(tmp_path, capsys):
    code = main(["live", str(ROOT / "runs/experiments/scale.toml"), "--out", str(tmp_path / "x"),
                 "--listen", f"tcp/127.0.0.1:{free_port()}"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("error: params.interface: the population interface") and "\n" not in err
    assert not (tmp_path / "x").exists()
