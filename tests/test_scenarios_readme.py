"""runs/scenarios/README.md's worked example, executed: its scenario and experiment file, run as written."""

import re
from pathlib import Path

import pandas as pd

from runs.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_scenario_runs_from_its_experiment_file(tmp_path, monkeypatch):
    text = (ROOT / "runs/scenarios/README.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, re.S)
    (toml,) = re.findall(r"```toml\n(.*?)```", text, re.S)
    (tmp_path / "dispersion.py").write_text(code)
    (tmp_path / "dispersion.toml").write_text(toml)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))  # worker processes import it too
    out = tmp_path / "results"
    assert main(["run", str(tmp_path / "dispersion.toml"), "--out", str(out), "--quiet"]) == 0
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs.robots) == [4, 4, 4, 8, 8, 8] and (runs.status == "ok").all()
    start_spacing = 0.3 / 2  # about half the corner's side, where they started
    assert (runs.mean_spacing_m > start_spacing).all()  # they dispersed
    assert len(pd.read_csv(out / "robots.csv")) == 3 * (4 + 8)
    assert main(["run", str(tmp_path / "dispersion.toml"), "--out", str(tmp_path / "x"),
                 "--set", "params.robots=40"]) == 2  # check(): 40 do not fit in the corner
