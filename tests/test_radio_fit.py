"""Range test and channel fit: the fit recovers the parameters our own model was run with."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from radio import phy
from radio.config import RadioConfig
from radio.fit import fit_range_test
from runs.cli import main
from runs.scenarios.radio_range import RANGE_TEST, RangeTestParams
from runs.spec import RecordSpec, RunSpec, run_seed

ROOT = Path(__file__).resolve().parents[1]

# Log-spaced receivers and five powers put many links in each power's transition region.
DISTANCES = [float(d) for d in np.round(np.geomspace(2, 60, 24), 3)]
PA_LEVELS = (3, 7, 11, 15, 19)


def simulated_range_test(config: RadioConfig, replicates: int, seed: int = 11, packets: int = 10):
    rows = []
    for rep in range(replicates):
        for pa in PA_LEVELS:
            params = RangeTestParams(pa_level=pa, packets=packets, rate_hz=10.0, distances_m=DISTANCES,
                                     radio=config)
            run = RunSpec("x", 0, "range_test", rep, run_seed(seed, rep), 10.0, params, RecordSpec(trajectories=False))
            rows += RANGE_TEST.run(run).robots
    return rows


def within_standard_errors(fit, truth: dict[str, float], k: float = 2.0) -> dict[str, float]:
    """How many of its own standard errors each estimate is from the truth (asserted under ``k``)."""
    off = {name: abs(getattr(fit, name) - value) / fit.standard_errors[name] for name, value in truth.items()}
    assert all(v < k for v in off.values()), off
    return off


@pytest.mark.parametrize("exponent, sigma, fading, reference_loss",
                         [(3.0, 4.0, 0.0, 46.68), (2.4, 3.0, 0.0, 55.0), (3.0, 4.0, 5.0, 46.68)])
def test_fit_recovers_the_model_it_was_simulated_with(exponent, sigma, fading, reference_loss):
    config = RadioConfig(path_loss_exponent=exponent, shadowing_sigma_db=sigma, reference_loss_db=reference_loss,
                         fading_sigma_db=fading, cutoff_dbm=-140.0)
    rows = simulated_range_test(config, replicates=12, packets=40)
    fit = fit_range_test([r["distance_to_transmitter_m"] for r in rows], [r["tx_power_dbm"] for r in rows],
                         [r["sent"] for r in rows], [r["received"] for r in rows],
                         config.noise_figure_db, phy.psdu_bytes(20))
    truth = {"path_loss_exponent": exponent, "reference_loss_db": reference_loss, "shadowing_sigma_db": sigma}
    if fading:
        truth["fading_sigma_db"] = fading
    else:
        assert fit.fading_sigma_db < 0.5
    within_standard_errors(fit, truth)


def test_fit_needs_two_powers():
    with pytest.raises(ValueError, match="two transmit powers"):
        fit_range_test([1.0, 2.0], [0.0, 0.0], [10, 10], [10, 0], 11.5, 31)


def test_range_test_cli_and_fit_file_round_trip(tmp_path, capsys):
    spec = tmp_path / "rt.toml"
    spec.write_text('scenario = "range_test"\nseed = 3\nreplicates = 4\nduration_s = 10.0\n'
                    '[params]\npackets = 10\nrate_hz = 2.0\n[grid]\npa_level = [3, 7]\n'
                    '[record]\ntrajectories = false\nmessages = true\n')
    out = tmp_path / "out"
    assert main(["run", str(spec), "--out", str(out), "--quiet"]) == 0
    import pandas as pd
    robots = pd.read_csv(out / "robots.csv")
    assert len(robots) == 8 * 16 and set(robots.pa_level) == {3, 7}
    assert (robots.prr.between(0, 1)).all() and robots.prr.iloc[0] >= robots.prr.iloc[15]
    messages = pd.read_csv(out / "messages/0000.csv.gz")
    assert set(messages.fate) <= {"received", "noise", "collision", "busy", "host_drop"}
    assert (messages.fate == "received").sum() == robots[robots.run_id == 0].received.sum()
    capsys.readouterr()
    assert main(["radio", "fit", str(out / "robots.csv"), "--out", str(tmp_path / "radio.toml")]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("path_loss_exponent=") and "shadowing_sigma_db=" in last
    loaded = RadioConfig().with_file(tmp_path / "radio.toml")
    assert loaded.path_loss_exponent > 0 and loaded.shadowing_sigma_db >= 0
    # the file loads into a scenario
    spec.write_text(spec.read_text().replace("[grid]", f'radio_file = "{tmp_path / "radio.toml"}"\n[grid]'))
    assert main(["run", str(spec), "--out", str(tmp_path / "calibrated"), "--quiet", "--runs", "1"]) == 0


def test_radio_fit_rejects_bad_files(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("distance_m,sent\n1,10\n")
    assert main(["radio", "fit", str(bad)]) == 2
    assert "needs columns" in capsys.readouterr().err
    assert main(["radio", "fit", str(tmp_path / "missing.csv")]) == 2


def test_the_epuck_range_test_fit_recovers_the_profile_within_its_standard_errors(tmp_path, capsys):
    """runs/experiments/range_test_epuck.toml as shipped (seed 002's design at table distances), then
    `testbed radio fit` on its robots.csv: the epuck_board profile's channel, its gains in the 1 m loss."""
    from radio.profiles import profile_config

    out = tmp_path / "rt"
    assert main(["run", str(ROOT / "runs/experiments/range_test_epuck.toml"), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["radio", "fit", str(out / "robots.csv"), "--out", str(tmp_path / "fit.toml")]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    got = dict(item.split("=") for item in last.split())
    board = profile_config("epuck_board")
    truth = {"path_loss_exponent": board.path_loss_exponent, "shadowing_sigma_db": board.shadowing_sigma_db,
             "fading_sigma_db": board.fading_sigma_db,
             "reference_loss_db": board.reference_loss_db - board.tx_gain_db - board.rx_gain_db}
    for name, value in truth.items():
        assert abs(float(got[name]) - value) < 2 * float(got[f"{name}_se"]), (name, got[name], value)
    runs = pd.read_csv(out / "runs.csv")
    d50 = runs.groupby("pa_level").d50_m.mean()
    assert 0.1 < d50[3] < d50[7] < d50[11] < 1.6  # table distances, inside the line


def test_radio_fit_checks_its_options(tmp_path, capsys):
    good = tmp_path / "m.csv"
    good.write_text("distance_m,sent,received,tx_power_dbm\n1,10,5,0\n2,10,1,-5\n")
    for bad in ("-5", "100000"):
        assert main(["radio", "fit", str(good), "--payload-bytes", bad, "--out", str(tmp_path / "x.toml")]) == 2
        assert capsys.readouterr().err.startswith("error: --payload-bytes: must be between 0 and 116")
    assert not (tmp_path / "x.toml").exists()
