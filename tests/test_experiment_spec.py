"""Experiment specs: the bundled ones load, and bad input is one line with exit status 2.

Nothing here runs an episode; a few tests run the two-tick preflight of one condition.
"""

from __future__ import annotations

import textwrap

import pytest

from lab.experiment import ExperimentOptions, plan_episodes, run_experiment
from lab.spec import bundled_experiment_names, load_experiment
from learning.model_lookup import bundled_model_names
from runtime import InputError
from runtime.cli import main

BUNDLED = [
    "adaptation",
    "figure5-left",
    "figure5-right",
    "leak-tau",
    "lesions",
    "no-walls",
    "obstacle-target",
    "online",
    "region-size",
    "rl-baselines",
    "training-size",
    "wall-reward",
]

LONG_EPISODES = {"online": 3600.0, "adaptation": 1800.0}  # [s]: learning needs longer episodes

MINIMAL = """
[experiment]
seeds = 2
duration = 1.0

[[condition]]
name = "random"
scenario = "random"
"""


def write_spec(tmp_path, text: str, name: str = "spec.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_the_bundled_experiments_load_with_the_paper_protocol():
    assert bundled_experiment_names() == BUNDLED
    for name in BUNDLED:
        spec = load_experiment(name)
        metric = {"wall-reward": "accumulated_reward_contact", "adaptation": "reward_after"}.get(
            name, "accumulated_reward"
        )
        duration = LONG_EPISODES.get(name, 600.0)  # [s] the paper's 10 minutes, but where learning needs longer
        assert (spec.seeds, spec.duration, spec.header.metric) == (20, duration, metric)
        assert spec.claims and spec.figures


def test_conditions_run_their_scenario_with_overrides_and_the_same_seeds():
    spec = load_experiment("leak-tau", seeds=3, duration=5.0)
    plan = plan_episodes(spec)
    names = [c.name for c in spec.conditions]
    assert len(plan.tasks) == len(names) * 3
    # Seed by seed, every condition in the spec's order: the same worlds start every condition.
    assert [(t.condition, t.seed) for t in plan.tasks[: len(names) + 1]] == [*((n, 1) for n in names), (names[0], 2)]
    taus = {"tau-0.1": 0.1, "tau-0.25": 0.25, "tau-0.5": 0.5, "tau-1": 1.0, "tau-2": 2.0}
    tau = {name: plan.scenarios[name].section("controller").tau_leak for name in taus}
    assert tau == taus
    assert {t.table["scenario"]["duration"] for t in plan.tasks} == {5.0}


def test_the_fingerprint_ignores_seed_count_and_report_tables_but_not_the_duration():
    base = plan_episodes(load_experiment("figure5-right", seeds=2, duration=5.0)).sha256
    assert plan_episodes(load_experiment("figure5-right", seeds=7, duration=5.0)).sha256 == base
    assert plan_episodes(load_experiment("figure5-right", seeds=2, duration=6.0)).sha256 != base


def test_a_field_that_changes_nothing_in_an_episode_stays_out_of_the_fingerprint(tmp_path):
    # record_region_values only shapes a recording: episodes run before it existed stay resumable.
    on = MINIMAL + '[[condition]]\nname = "leaky"\nscenario = "continuous-leaky"\n'
    off = on + "set = { controller.record_region_values = false }\n"
    margin = on + "set = { controller.replace_margin = 0.3 }\n"
    plans = [plan_episodes(load_experiment(str(write_spec(tmp_path, text)))) for text in (on, off, margin)]
    assert "record_region_values" not in plans[0].fingerprint["conditions"]["leaky"]["controller"]
    assert plans[0].sha256 == plans[1].sha256
    assert plans[0].sha256 != plans[2].sha256  # a field that does define the episode still counts


def test_overrides_may_be_nested_or_dotted_tables(tmp_path):
    path = write_spec(
        tmp_path,
        MINIMAL
        + """
        [[condition]]
        name = "nested"
        scenario = "continuous-leaky"
        set = { controller = { tau_leak = 0.25 } }

        [[condition]]
        name = "dotted"
        scenario = "continuous-leaky"
        set = { "controller.tau_leak" = 0.25 }
        """,
    )
    plan = plan_episodes(load_experiment(str(path)))
    assert plan.scenarios["nested"].section("controller").tau_leak == 0.25
    assert plan.fingerprint["conditions"]["nested"] == plan.fingerprint["conditions"]["dotted"]


def test_a_relative_scenario_path_is_relative_to_the_spec(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "quick.toml").write_text('[scenario]\nduration = 3.0\n[controller]\nkind = "random"\n')
    path = write_spec(
        tmp_path,
        """
        [[condition]]
        name = "quick"
        scenario = "mine/quick.toml"
        """,
    )
    plan = plan_episodes(load_experiment(str(path), seeds=1, duration=2.0))
    assert plan.scenarios["quick"].name == "quick"


BAD_SPECS = [
    ("[experiment\n", "not valid TOML"),
    ("[experiment]\nseeds = 0\n[[condition]]\nname='a'\nscenario='random'\n", "[experiment] seeds = 0: expected >= 1"),
    (
        "[experiment]\ntest = 't'\n[[condition]]\nname='a'\nscenario='random'\n",
        "[experiment] test = string 't': expected one of 'mann-whitney', 'welch'",
    ),
    ("[experiment]\nsedes = 3\n", "[experiment]: unknown key 'sedes' (did you mean 'seeds'?)"),
    ("[experiment]\n", "no [[condition]]"),
    ("[condition]\nname = 'a'\nscenario = 'random'\n", "condition must be written as [[condition]] tables"),
    ("[[condition]]\nname = 'a'\n", "[[condition]] 1: missing key 'scenario'"),
    ("[[condition]]\nname = 'a b'\nscenario = 'random'\n", "[[condition]] 1 name = string 'a b': expected a name"),
    (
        "[[condition]]\nname='a'\nscenario='random'\n[[condition]]\nname='a'\nscenario='serial'\n",
        "condition 'a': the name is used twice",
    ),
    (
        "[[condition]]\nname='a'\nscenario='random'\nset = { tau_leak = 1 }\n",
        "condition 'a' set: key 'tau_leak': expected section.key",
    ),
    (
        "[[condition]]\nname='a'\nscenario='random'\nset = { scenario.seed = 3 }\n",
        "condition 'a' set: scenario.seed is set by the experiment",
    ),
    (
        "[[condition]]\nname='a'\nscenario='random'\n[[claim]]\ntext='x'\nkind='greater'\na='a'\nb='z'\n",
        "[[claim]] 1: unknown condition 'z' (conditions: a)",
    ),
    (
        "[[condition]]\nname='a'\nscenario='random'\n[[claim]]\ntext='x'\nkind='similar'\nconditions=['a']\n",
        "[[claim]] 1: kind 'similar' needs conditions",
    ),
    (
        "[[condition]]\nname='a'\nscenario='random'\n[[figure]]\nkind='sweep'\nfile='s.png'\nmetric='m'\n"
        "conditions=['a']\nx=[1, 2]\n",
        "[[figure]] 1 x: expected one value per condition (1), got 2",
    ),
    (
        "[[condition]]\nname='a'\nscenario='random'\n[[figure]]\nkind='bars'\nfile='../s.png'\nmetric='m'\n",
        "[[figure]] 1 file = string '../s.png': expected a file name ending in .png",
    ),
    ("[[condition]]\nname='a'\nscenario='random'\n[plot]\n", "unknown table 'plot'"),
]


@pytest.mark.parametrize("text, expected", BAD_SPECS, ids=[e for _, e in BAD_SPECS])
def test_a_bad_spec_is_one_line_naming_the_file_and_key(tmp_path, text, expected):
    path = write_spec(tmp_path, text)
    with pytest.raises(InputError) as caught:
        plan_episodes(load_experiment(str(path)))
    message = str(caught.value)
    assert expected in message
    assert message.startswith(str(path)) and "\n" not in message


def test_a_bad_override_names_the_condition_and_the_scenario_key(tmp_path):
    path = write_spec(
        tmp_path,
        MINIMAL
        + """
        [[condition]]
        name = "leaky"
        scenario = "continuous-leaky"
        set = { controller.tau_leak = -1 }
        """,
    )
    with pytest.raises(InputError, match=r"condition 'leaky': .*\[controller\] tau_leak = -1: expected > 0 \[s\]"):
        plan_episodes(load_experiment(str(path)))


def test_an_unknown_experiment_lists_the_bundled_ones(capsys):
    assert main(["experiment", "figure6"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "schemabot experiment: error: no bundled experiment named 'figure6' (bundled: adaptation, figure5-left, "
        "figure5-right, leak-tau, lesions, no-walls, obstacle-target, online, region-size, rl-baselines, "
        "training-size, wall-reward; "
        "or give a path to a .toml file)\n"
    )


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--seeds", "0"], "argument --seeds: expected an integer >= 1, got '0'"),
        (["--duration", "-5"], "argument --duration: expected a number > 0, got '-5'"),
        (["--engine", "slurm"], "argument --engine: invalid choice: 'slurm'"),
        (["--engine", "local", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --engine dask"),
    ],
)
def test_a_bad_flag_is_one_line_and_exit_2(tmp_path, capsys, argv, expected):
    try:
        code = main(["experiment", "figure5-right", "--out", str(tmp_path / "out"), *argv])
    except SystemExit as exit_:  # argparse's own checks exit; ours return
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2
    assert expected in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_the_list_names_each_bundled_experiment(capsys):
    assert main(["experiment", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == BUNDLED
    conditions = len(load_experiment(BUNDLED[1]).conditions)
    assert f"({conditions} conditions, 20 seeds x 600 s)" in lines[1]


def test_a_missing_bundled_model_stops_before_anything_is_written(tmp_path, capsys):
    path = write_spec(
        tmp_path,
        MINIMAL
        + """
        [[condition]]
        name = "n7"
        scenario = "continuous-leaky"
        set = { controller.model = "n7" }
        """,
    )
    out = tmp_path / "out"
    assert main(["experiment", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "condition 'n7': scenarios/continuous-leaky.toml: [controller] model 'n7': no bundled model" in err
    assert f"bundled: {', '.join(bundled_model_names())};" in err  # every bundled model, named
    assert "default" in bundled_model_names()
    assert not out.exists()


def test_a_metric_that_no_episode_reports_is_refused_before_running(tmp_path):
    path = write_spec(tmp_path, MINIMAL.replace("duration = 1.0", "duration = 1.0\nmetric = 'score'"))
    with pytest.raises(
        InputError,
        match=r"\[experiment\] metric: 'score' is not a figure of condition 'random' "
        r"\(its figures: .*accumulated_reward",
    ):
        run_experiment(load_experiment(str(path)), ExperimentOptions(out=tmp_path / "out", progress=None))
    assert not (tmp_path / "out").exists()
