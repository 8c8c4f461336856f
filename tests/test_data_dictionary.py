"""The results pages: generated from the code, current, and describing every column a run writes."""

import pytest

from runs import data_dictionary
from runs.data_dictionary import result_columns
from runs.results import dict_rows
from runs.scenarios import SCENARIOS, get_scenario
from runs.spec import RecordSpec, RunSpec

SMALL_RUNS = [  # (scenario, params, duration_s): short runs that write each scenario's columns
    ("avoid", {"robots": 3}, 2.0),
    ("avoid", {"robots": 3, "controller": "beacon", "radio": {}}, 2.0),
    ("range_test", {"packets": 5, "receivers": 3}, 5.0),
    ("lamp", {"robots": 4, "random_phase_s": 1.0, "phase_timeout_s": 2.0}, 6.0),
    ("scale", {"robots": 4}, 1.0),
    ("autopercep", {"robots": 2}, 0.3),
    ("chain", {"mode": "dataset"}, 1.0),
    ("chain", {"mode": "estimate", "training_steps": 10, "epochs": 2, "comm_every_steps": 5}, 1.0),
    ("caging", {"chain": {"mode": "estimate", "head_v_m_s": 0.02, "training_steps": 10, "epochs": 2}}, 1.0),
    ("box_transport", {}, 1.0),
    ("assist", {}, 2.0),
    ("leader_follower", {"robots": 3}, 1.0),
]


def test_the_pages_in_docs_results_are_what_the_code_says():
    assert data_dictionary.main(["--check"]) == 0, "run `make docs` and commit docs/results/"


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_every_parameter_is_described(scenario):
    _, params, _ = result_columns(scenario)
    assert [c.name for c in params if not c.meaning] == []


def test_every_scenario_has_a_small_run_here():
    assert {name for name, _, _ in SMALL_RUNS} == set(SCENARIOS)


@pytest.mark.parametrize("scenario, params, duration_s", SMALL_RUNS,
                         ids=[f"{s}-{i}" for i, (s, _, _) in enumerate(SMALL_RUNS)])
def test_every_column_a_run_writes_is_described(scenario, params, duration_s):
    spec = get_scenario(scenario)
    run = RunSpec("0000", 0, scenario, 0, 7, duration_s, spec.Params(**params), RecordSpec(trajectories=False))
    result = spec.run(run)
    runs, _, robots = result_columns(scenario)
    assert sorted(set(result.metrics) - {c.name for c in runs}) == []
    written = {k for row in result.robots for k in row} | {"run_id"}
    assert sorted(written - {c.name for c in robots}) == []
    columns, _ = dict_rows(result.robots)
    documented = [c.name for c in robots if c.name in columns]
    assert columns == documented, "robots.csv's columns come in the order its page lists them"
