"""Radio profiles: loaded by name, per node, the lamp's default; the generic profile gives the old results."""

import csv
import gzip
import hashlib
from dataclasses import replace
from pathlib import Path

import pytest
import simpy

from radio.config import RadioConfig
from radio.network import RadioNetwork
from radio.phy import path_loss_db
from radio.profiles import node_config, profile_config, profile_names, profile_values
from runs.cli import main
from runs.scenarios.lamp import LampParams
from testbed.rng import Streams

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests/data"


def columns_of(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open() as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames), list(reader)


RENAMED = {"robots": {"relay": "is_relay"}}
"""Columns renamed since d30d4ce: robots.csv's boolean ``relay`` (``relay`` in runs.csv is a robot id)."""


def test_generic_profile_gives_the_results_made_before_profiles_byte_for_byte(tmp_path):
    """tests/data/lamp_golden_*.csv were written by commit d30d4ce (no profiles yet); every column they
    have must come out the same, to the byte (the parameters now split between runs.csv and params.csv,
    and the renamed columns under their new names), and so must the message logs and trajectories. One
    value changed meaning on purpose: runs.csv's ``robot_collisions`` counts each contact between two
    robots once, where d30d4ce summed the robots' counts and so counted it twice."""
    out = tmp_path / "golden"
    assert main(["run", str(DATA / "lamp_golden.toml"), "--out", str(out), "--quiet", "--jobs", "1",
                 "--set", "params.radio_profile=generic"]) == 0
    _, params = columns_of(out / "params.csv")
    for table in ("runs", "robots"):
        old_columns, old_rows = columns_of(DATA / f"lamp_golden_{table}.csv")
        _, new_rows = columns_of(out / f"{table}.csv")
        if table == "runs":
            new_rows = [{**p, **r} for r, p in zip(new_rows, params, strict=True)]
            for row in old_rows:
                row["robot_collisions"] = str(int(row["robot_collisions"]) // 2)
        names = {c: RENAMED.get(table, {}).get(c, c) for c in old_columns}
        assert set(names.values()) <= set(new_rows[0])
        assert [[r[names[c]] for c in old_columns] for r in new_rows] == [[r[c] for c in old_columns]
                                                                          for r in old_rows]
    for line in (DATA / "lamp_golden.sha256").read_text().splitlines():
        digest, name = line.split()
        assert hashlib.sha256(gzip.decompress((out / name).read_bytes())).hexdigest() == digest, name


def test_profiles_load_by_name_and_every_value_is_a_radio_parameter():
    assert {"generic", "micaz", "epuck_board", "epuck_board_reciprocal"} <= set(profile_names())
    assert profile_config("generic") == RadioConfig()
    for name in profile_names():
        profile_values(name)  # raises on an unknown parameter
    with pytest.raises(ValueError, match="unknown radio profile 'nope'"):
        profile_values("nope")


def test_a_fixed_node_takes_only_the_node_part_of_its_profile():
    robots = profile_config("epuck_board")
    base = node_config(robots, "micaz")
    assert base.fading_sigma_db == robots.fading_sigma_db and base.path_loss_exponent == robots.path_loss_exponent
    assert base.rx_gain_db == 0.0 and robots.rx_gain_db < -10


def test_lamp_params_lay_the_radio_table_over_the_profile():
    p = LampParams(radio={"tx_power_dbm": -5.0})
    board = profile_config("epuck_board")
    assert p.radio == replace(board, tx_power_dbm=-5.0)
    assert LampParams(radio_profile="generic").radio == RadioConfig()


def test_bad_profile_names_are_one_line_errors(tmp_path, capsys):
    for key in ("params.radio_profile", "params.basestation_radio_profile"):
        code = main(["run", str(ROOT / "runs/experiments/lamp_small.toml"), "--out", str(tmp_path / "x"),
                     "--set", f"{key}=nosuch"])
        err = capsys.readouterr().err.strip()
        assert code == 2 and err.startswith(f"error: {key}: unknown radio profile 'nosuch'"), err
        assert "\n" not in err and not (tmp_path / "x").exists()


@pytest.mark.parametrize("medium", ["array", "reference"])
def test_gains_per_node_and_direction_shift_the_received_power(medium):
    env = simpy.Environment()
    config = RadioConfig(shadowing_sigma_db=0.0)
    net = RadioNetwork(env, config, Streams(1).get, record=True, medium=medium)
    net.add_node(0, (0.0, 0.0, 0.0), replace(config, tx_gain_db=-3.0, rx_gain_db=-20.0))
    net.add_node(1, (2.0, 0.0, 0.0), replace(config, rx_gain_db=-7.0))
    net.add_node(2, (2.0, 0.0, 0.0))
    m = net.medium
    free = float(path_loss_db(2.0))
    assert m.received_power_dbm(0, [1, 2]) == pytest.approx([-3.0 - 7.0 - free, -3.0 - free])
    assert m.received_power_dbm(1, [0]) == pytest.approx([-20.0 - free])
    # the cutoff range is bounded by the best receiver's gain
    assert m.cutoff_range_m(0) == pytest.approx(10 ** ((-3.0 + 0.0 + 110.0 - 46.68) / 30))
