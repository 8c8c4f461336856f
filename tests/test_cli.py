"""The command line: determinism, resume, parallel jobs, errors, rendering."""

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from runs.cli import main

ROOT = Path(__file__).resolve().parents[1]

AVOID_SHORT = """
name = "avoid_short"
scenario = "avoid"
seed = {seed}
replicates = 3
duration_s = 15.0
[params]
robots = 6
[record]
trajectories = true
"""


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def write_spec(tmp_path, text, name="exp.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def run_cli(*args):
    return main(["run", *map(str, args), "--quiet"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    spec = write_spec(tmp, AVOID_SHORT.format(seed=4))
    assert run_cli(spec, "--out", tmp / "a", "--jobs", "1") == 0
    return spec, tmp / "a"


def test_same_seed_gives_a_byte_identical_folder(reference, tmp_path):
    spec, first = reference
    assert run_cli(spec, "--out", tmp_path / "b", "--jobs", "1") == 0
    assert digest(first) == digest(tmp_path / "b")
    for name in ("experiment.toml", "manifest.json", "runs.csv", "robots.csv",
                 "trajectories/0000.csv.gz", "trajectories/0002.csv.gz"):
        assert (first / name).exists()


def test_jobs_do_not_change_the_bytes(reference, tmp_path):
    spec, first = reference
    assert run_cli(spec, "--out", tmp_path / "b", "--jobs", "2") == 0
    assert digest(first) == digest(tmp_path / "b")


def test_another_seed_gives_other_trajectories(reference, tmp_path):
    spec, first = reference
    assert run_cli(spec, "--out", tmp_path / "b", "--seed", "5") == 0
    assert (first / "trajectories/0000.csv.gz").read_bytes() != (tmp_path / "b/trajectories/0000.csv.gz").read_bytes()


def test_resume_completes_an_interrupted_folder(reference, tmp_path, capsys):
    spec, first = reference
    partial = tmp_path / "b"
    shutil.copytree(first, partial)
    # as if the process died after run 0000: later checkpoints, their files and the tables are missing
    for name in ("runs.csv", "robots.csv", ".progress/0001.json", ".progress/0002.json",
                 "trajectories/0001.csv.gz", "trajectories/0002.csv.gz"):
        (partial / name).unlink()
    capsys.readouterr()
    assert run_cli(spec, "--out", partial) == 0
    assert "ran=2 skipped=1" in capsys.readouterr().out
    assert digest(first) == digest(partial)


def test_killed_run_resumes_to_the_same_bytes(reference, tmp_path):
    spec, first = reference
    out = tmp_path / "b"
    proc = subprocess.Popen([sys.executable, "-m", "runs.cli", "run", str(spec), "--out", str(out),
                             "--jobs", "1", "--quiet"], cwd=Path(__file__).parents[1])
    try:
        progress = out / ".progress"
        for _ in range(600):
            if progress.exists() and any(progress.glob("*.json")):
                break
            if proc.poll() is not None:
                break
            subprocess.run(["sleep", "0.05"])
        proc.kill()
    finally:
        proc.wait()
    assert run_cli(spec, "--out", out) == 0
    assert digest(first) == digest(out)


def test_a_folder_of_another_experiment_is_refused(reference, tmp_path, capsys):
    _spec, first = reference
    other = write_spec(tmp_path, AVOID_SHORT.format(seed=9), "other.toml")
    before = digest(first)
    assert run_cli(other, "--out", first) == 2
    assert "different experiment" in capsys.readouterr().err
    assert digest(first) == before


@pytest.mark.parametrize("edit, field", [
    ("robots = 6\nspeed = 3", "params.speed"),
    ('robots = "six"', "params.robots"),
    ("robots = 6000", "params.robots"),
    ("robots = 6\nplatform = 'roomba'", "params.platform"),
])
def test_malformed_params_are_one_line_errors(tmp_path, capsys, edit, field):
    spec = write_spec(tmp_path, AVOID_SHORT.format(seed=1).replace("robots = 6", edit))
    out = tmp_path / "out"
    assert run_cli(spec, "--out", out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and field in err
    assert not out.exists()


@pytest.mark.parametrize("edit, field", [
    (("duration_s = 15.0", "duration_s = -1.0"), "duration_s"),
    (("seed = 1", "seed = 1\ncolour = 'red'"), "colour"),
    (('scenario = "avoid"', 'scenario = "soccer"'), "scenario"),
    (("[record]", "[grid]\nwheels = [1]\n[record]"), "grid.wheels"),
    (("duration_s = 15.0", "duration_s = 15.0 +"), "invalid TOML"),
])
def test_malformed_specs_are_one_line_errors(tmp_path, capsys, edit, field):
    spec = write_spec(tmp_path, AVOID_SHORT.format(seed=1).replace(*edit))
    out = tmp_path / "out"
    assert run_cli(spec, "--out", out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err
    assert not out.exists()


def test_console_script_exits_2_on_bad_input(tmp_path):
    spec = write_spec(tmp_path, AVOID_SHORT.format(seed=1).replace("robots = 6", "robots = -3"))
    proc = subprocess.run([sys.executable, "-m", "runs.cli", "run", str(spec), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()] and "params.robots" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_set_and_runs_override_the_spec(tmp_path):
    spec = write_spec(tmp_path, AVOID_SHORT.format(seed=1))
    out = tmp_path / "o"
    assert run_cli(spec, "--out", out, "--runs", "1", "--set", "params.robots=3", "--set", "duration_s=2") == 0
    import pandas as pd
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs.robots) == [3] and list(runs.sim_time_s) == [2.0]
    assert len(pd.read_csv(out / "robots.csv")) == 3


def test_a_run_that_raises_is_recorded_and_the_others_go_on(tmp_path, monkeypatch):
    from runs import scenarios
    monkeypatch.setitem(scenarios.SCENARIOS, "flaky", "tests.flaky_scenario:FLAKY")
    spec = write_spec(tmp_path, AVOID_SHORT.format(seed=1).replace('"avoid"', '"flaky"'))
    out = tmp_path / "o"
    assert run_cli(spec, "--out", out, "--jobs", "1") == 0
    import pandas as pd
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs.status) == ["ok", "error", "ok"]
    assert "replicate 1 always fails" in (out / "logs/0001.log").read_text()


def test_render_png_and_mp4(reference, tmp_path):
    import cv2

    _, first = reference
    assert main(["render", str(first), "--run", "0001", "--out", str(tmp_path / "t.png")]) == 0
    image = cv2.imread(str(tmp_path / "t.png"))
    assert image is not None and image.std() > 10
    assert main(["render", str(first), "--run", "0001", "--out", str(tmp_path / "t.mp4")]) == 0
    video = cv2.VideoCapture(str(tmp_path / "t.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 151  # t = 0 to 15 s inclusive at 10 Hz
    ok, frame = video.read()
    assert ok and frame.std() > 10
    assert main(["render", str(first), "--run", "0001", "--out", str(tmp_path / "t.webm"), "--speed", "4"]) == 0
    video = cv2.VideoCapture(str(tmp_path / "t.webm"))
    assert video.read()[0] and video.get(cv2.CAP_PROP_FPS) == pytest.approx(40.0)  # 10 Hz samples, 4x
    assert main(["render", str(first), "--run", "0001", "--out", str(tmp_path / "t.webm"), "--speed", "0"]) == 2
    assert main(["render", str(first), "--run", "0009", "--out", str(tmp_path / "x.png")]) == 2


def test_help_on_every_verb():
    for verb in ("run", "render"):
        proc = subprocess.run([sys.executable, "-m", "runs.cli", verb, "--help"], capture_output=True, text=True,
                              cwd=Path(__file__).parents[1], env={**os.environ})
        assert proc.returncode == 0 and "usage" in proc.stdout


def test_runs_n_samples_across_the_grid_and_a_folder_grows_with_a_larger_n(tmp_path):
    import pandas as pd

    from runs.scenarios import expand
    from runs.spec import load_experiment

    lamp = ROOT / "runs/experiments/lamp.toml"
    eight = expand(load_experiment(lamp, max_runs=8))
    points = {(r.params.scheme, r.params.first, r.params.second) for r in eight}
    assert len(points) == 8 and {r.replicate for r in eight} == {0}  # every combination and scheme once
    every = {r.run_id: r for r in expand(load_experiment(lamp))}
    assert all(every[r.run_id] == r for r in eight)  # the same runs, with their ids in the whole experiment
    assert {r.run_id for r in expand(load_experiment(lamp, max_runs=3))} < {r.run_id for r in eight}
    # a folder made with --runs 2 grows with --runs 4, and then without --runs, to the bytes of a whole run
    spec = tmp_path / "avoid.toml"
    spec.write_text((ROOT / "runs/experiments/avoid.toml").read_text())
    args = ["run", str(spec), "--quiet", "--set", "replicates=4", "--set", "duration_s=10"]
    assert main([*args, "--out", str(tmp_path / "grown"), "--runs", "2"]) == 0
    assert len(pd.read_csv(tmp_path / "grown/runs.csv")) == 2
    assert main([*args, "--out", str(tmp_path / "grown"), "--runs", "3"]) == 0
    assert main([*args, "--out", str(tmp_path / "grown")]) == 0
    assert main([*args, "--out", str(tmp_path / "whole")]) == 0
    for name in ("runs.csv", "robots.csv", "experiment.toml", "manifest.json"):
        assert (tmp_path / "grown" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_progress_goes_to_plain_lines_when_stderr_is_not_a_terminal(tmp_path):
    import io

    from runs.runner import ProgressLines, progress_bar

    stream = io.StringIO()
    lines = ProgressLines(40, "lamp", stream, every_s=0.0)
    for _ in range(40):
        lines.update()
    out = stream.getvalue().splitlines()
    assert len(out) == 20 and out[-1].startswith("lamp: 40/40 runs (100%)")  # every 5 %
    assert isinstance(progress_bar(10, "x", True), ProgressLines)  # pytest's stderr is not a terminal
    # a piped `testbed run` prints progress lines on stderr
    spec = tmp_path / "a.toml"
    spec.write_text(AVOID_SHORT.format(seed=1))
    done = subprocess.run([sys.executable, "-m", "runs.cli", "run", str(spec), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0 and "avoid_short: 3/3 runs (100%)" in done.stderr


def test_filesystem_errors_are_one_line_and_exit_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    spec = tmp_path / "a.toml"
    spec.write_text(AVOID_SHORT.format(seed=1))
    for args in (["run", str(spec), "--out", str(blocker), "--quiet"],
                 ["run", str(spec), "--out", str(blocker / "sub"), "--quiet"]):
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("error: ") and "Traceback" not in err, err
    assert blocker.read_text() == "not a folder"


def test_an_unwritable_place_is_one_line_and_exit_2(tmp_path, capsys):
    """sysfs refuses new files even to root, who ignores a folder's permission bits: run, plot, render and
    radio fit writing there each say so in one line."""
    unwritable = Path("/sys/kernel")
    if not unwritable.is_dir() or (unwritable / "x").exists():
        pytest.skip("needs sysfs")
    spec = tmp_path / "a.toml"
    spec.write_text(AVOID_SHORT.format(seed=1))
    lamp = ["--set", "replicates=1", "--set", "duration_s=20", "--set", "params.random_phase_s=5",
            "--set", "params.phase_timeout_s=5"]
    assert main(["run", str(ROOT / "runs/experiments/lamp_small.toml"), "--out", str(tmp_path / "ok"), "--quiet",
                 "--runs", "1", *lamp]) == 0
    rt = tmp_path / "rt.toml"
    rt.write_text('scenario = "range_test"\nseed = 3\nreplicates = 1\nduration_s = 5.0\n'
                  '[params]\npackets = 5\n[grid]\npa_level = [3, 7]\n')
    assert main(["run", str(rt), "--out", str(tmp_path / "rt"), "--quiet"]) == 0
    capsys.readouterr()
    for args in (["run", str(spec), "--out", str(unwritable / "testbed_out"), "--quiet"],
                 ["plot", str(tmp_path / "ok"), "--out", str(unwritable / "x.png")],
                 ["render", str(tmp_path / "ok"), "--run", "0000", "--out", str(unwritable / "x.png")],
                 ["render", str(tmp_path / "ok"), "--run", "0000", "--out", str(unwritable / "x.webm")],
                 ["radio", "fit", str(tmp_path / "rt/robots.csv"), "--out", str(unwritable / "x.toml")]):
        code = main(args)
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and err.startswith("error: ") and "Traceback" not in err, \
            (args, err)


def test_agent_help_works(capsys):
    for flag in ("-h", "--help"):
        with pytest.raises(SystemExit) as exit_:
            main(["agent", flag])
        assert exit_.value.code == 0 and "--robot" in capsys.readouterr().out


def test_values_loaded_from_files_are_recorded_and_a_changed_file_stops_a_resume(tmp_path, capsys):
    import pandas as pd

    radio = tmp_path / "radio.toml"
    radio.write_text("[radio]\npath_loss_exponent = 2.5\nshadowing_sigma_db = 3.0\n")
    spec = tmp_path / "rt.toml"
    spec.write_text('scenario = "range_test"\nseed = 3\nreplicates = 2\nduration_s = 5.0\n'
                    f'[params]\npackets = 5\nrate_hz = 2.0\nradio_file = "{radio}"\n'
                    '[params.radio]\nshadowing_sigma_db = 2.0\n[grid]\npa_level = [3, 7]\n'
                    '[record]\ntrajectories = false\n')
    out = tmp_path / "out"
    assert main(["run", str(spec), "--out", str(out), "--quiet", "--runs", "2"]) == 0
    runs = pd.read_csv(out / "runs.csv")
    assert (runs["radio.path_loss_exponent"] == 2.5).all()  # from the file
    assert (runs["radio.shadowing_sigma_db"] == 2.0).all()  # [params.radio] over the file
    manifest = (out / "manifest.json").read_text()
    assert f"radio_file={radio}" in manifest and "radio_profile=generic" in manifest
    radio.write_text("[radio]\npath_loss_exponent = 3.5\n")
    capsys.readouterr()
    assert main(["run", str(spec), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --out:") and "radio_file" in err and len(err.splitlines()) == 1
    assert len(pd.read_csv(out / "runs.csv")) == 2  # nothing was run or rewritten


def test_read_results_keeps_run_ids_as_the_files_name_them(tmp_path):
    from runs.results import read_results

    spec = tmp_path / "a.toml"
    spec.write_text(AVOID_SHORT.format(seed=1))
    assert main(["run", str(spec), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    runs, robots = read_results(tmp_path / "o")
    assert list(runs.run_id) == ["0000", "0001", "0002"] and robots.run_id.iloc[0] == "0000"
    assert all((tmp_path / "o/trajectories" / f"{r}.csv.gz").exists() for r in runs.run_id)


def test_booleans_for_numbers_and_backwards_windows_are_refused(tmp_path, capsys):
    lamp = str(ROOT / "runs/experiments/lamp_small.toml")
    for setting, expected in (("params.robots=true", "error: params.robots: expected a number, got true"),
                              ("params.tracker_outages=[[50,10]]", "error: params.tracker_outages: window [50, 10]"),
                              ("params.basestation_off=[[-1,10]]", "error: params.basestation_off: window [-1, 10]")):
        assert main(["run", lamp, "--out", str(tmp_path / "x"), "--set", setting]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(expected) and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x").exists()


def test_tables_of_what_finished_appear_while_an_experiment_runs(tmp_path, monkeypatch):
    import runs.runner as runner
    from runs.spec import load_experiment

    seen = []
    assemble = runner.assemble

    def watching(out, runs, shown):
        written = assemble(out, runs, shown)
        seen.append(len(written))
        return written
    monkeypatch.setattr(runner, "assemble", watching)
    spec = tmp_path / "a.toml"
    spec.write_text(AVOID_SHORT.format(seed=1))
    runner.run_experiment(load_experiment(spec), tmp_path / "o", jobs=1, progress=False, tables_every_s=0.0)
    assert seen == [1, 2, 3, 3]  # after each run, then the final tables


@pytest.mark.parametrize("path", sorted(Path("runs/experiments").glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_experiment_file_loads_and_expands(path):
    from runs.scenarios import expand
    from runs.spec import load_experiment

    assert expand(load_experiment(path))
