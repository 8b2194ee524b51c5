"""`phyre-ros paper-study`: Table 1 over folds, unit by unit, resumable. The graph test runs two folds
of agents that need no training (Table 1's names, cheap models) through the real node graph; the
table must be the mean and std of the runs' own numbers."""
import json
import subprocess
import sys

import numpy as np
import pytest

import phyre_ros.paper_study as paper_study
from phyre_ros.paper_study import PaperStudyConfig, run_paper_study, unit_name, write_table
from phyre_ros.study import Agent, StudyConfig

# Table 1's agent names, served by models that need no training: the gain of τ′ = 10 over τ′ = 0
# is then the simulator's own.
CHEAP = (Agent("dec_joint_tau0", "oracle", "touch", 1, (0,)),
         Agent("dec_joint_tau10", "oracle", "touch", 1, (10,)))
SMALL = PaperStudyConfig(setups=("ball_within_template",), folds=(0, 1), k=10, test_tasks=25,
                         agents=tuple(a.name for a in CHEAP))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("paper")
    summary = run_paper_study(SMALL, root / "work", root / "results", agents=CHEAP)
    return root, summary


@pytest.mark.slow
def test_table1_is_the_mean_and_std_of_each_folds_own_reports(study):
    root, summary = study
    results = root / "results"
    for agent, row in (("dec_joint_tau0", "Dec[Joint] 1f, τ′ = 0"),
                       ("dec_joint_tau10", "Dec[Joint] 1f, τ′ = 10")):
        reports = [json.loads((results / unit_name("ball_within_template", f) / f"{agent}.json")
                              .read_text()) for f in (0, 1)]
        assert [r["config"]["fold"] for r in reports] == [0, 1]
        own = [100 * r["auccess"] for r in reports]
        cell = summary["table1"][row]["within"]
        assert cell["folds"] == [0, 1]
        assert cell["auccess_mean"] == pytest.approx(np.mean(own))
        assert cell["auccess_std"] == pytest.approx(np.std(own))
        # the cap of ranking K actions, recomputed from the cache, is what the search reported
        caps = [e["rows"]["OPTIMAL(10)"][0] for e in summary["per_fold"]]
        assert caps == pytest.approx([100 * r["optimal_auccess"] for r in reports])
    gain = summary["gain_tau_prime_10"]["within"]
    assert gain["gains"] == pytest.approx(
        [e["rows"]["Dec[Joint] 1f, τ′ = 10"][0] - e["rows"]["Dec[Joint] 1f, τ′ = 0"][0]
         for e in summary["per_fold"]])
    text = (results / "table1.md").read_text()
    assert "2 of 10 folds (0, 1)" in text and "| Dec[Joint] 1f, τ′ = 10 |" in text
    assert (results / "table1.png").stat().st_size > 0
    assert json.loads((results / "table1.json").read_text())["per_fold"][1]["fold"] == 1


@pytest.mark.slow
def test_a_finished_unit_is_not_run_again_and_an_unfinished_one_resumes(study, monkeypatch):
    root, summary = study
    results, work = root / "results", root / "work"
    stages = json.loads((work / "within_f1" / "study.json").read_text())["stages"]
    # as if the run stopped after fold 1's evaluations, before its results were copied
    for path in (results / "within_f1").iterdir():
        path.unlink()
    (results / "within_f1").rmdir()
    ran = []
    real = paper_study.run_study
    monkeypatch.setattr(paper_study, "run_study",
                        lambda config, *a, **kw: ran.append(config.fold) or real(config, *a, **kw))
    again = run_paper_study(SMALL, work, results, agents=CHEAP)
    assert ran == [1]  # fold 0 was finished
    assert json.loads((work / "within_f1" / "study.json").read_text())["stages"] == stages
    assert again["table1"] == summary["table1"]  # evaluated nothing again


def test_a_results_directory_holds_one_kind_of_study(tmp_path):
    paper_study._check_results_dir(SMALL, tmp_path)
    paper_study._check_results_dir(PaperStudyConfig(folds=(0, 1, 2, 3), k=10, test_tasks=25,
                                                    agents=SMALL.agents), tmp_path)  # more folds
    with pytest.raises(ValueError, match="other settings.*'k': \\(10, 1000\\)"):
        paper_study._check_results_dir(PaperStudyConfig(k=1000, test_tasks=25,
                                                        agents=SMALL.agents), tmp_path)


def test_units_run_fold_by_fold_so_a_partial_study_covers_both_setups():
    config = PaperStudyConfig(folds=(0, 1))
    assert [unit_name(*u) for u in config.units()] == ["within_f0", "cross_f0", "within_f1",
                                                        "cross_f1"]


def test_a_finished_units_training_data_is_deleted_and_no_other(tmp_path, monkeypatch):
    import phyre_learning.dataset
    monkeypatch.setattr(phyre_learning.dataset, "DATA_ROOT", tmp_path)
    config = StudyConfig(setup="ball_within_template", fold=3)
    name = paper_study.train_config("dqn", config).data_config().name
    other = paper_study.train_config("dqn", StudyConfig(fold=4)).data_config().name
    for directory in (f"{name}_0123abcd", f"{other}_0123abcd"):
        (tmp_path / directory).mkdir()
        (tmp_path / directory / "frames.npy").write_bytes(b"x")
    paper_study._drop_training_data(config, ("dqn", "dec_joint_tau10"))
    assert [p.name for p in tmp_path.iterdir()] == [f"{other}_0123abcd"]


def test_the_command_refuses_unknown_setups_and_an_empty_results_directory(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "phyre_ros.cli", "paper-study", *args],
                              capture_output=True, text=True, timeout=120)
    bad = run("--setups", "ball_within_template,sideways", "--work", str(tmp_path / "w"),
              "--results", str(tmp_path / "r"))
    assert bad.returncode == 2 and "unknown setups ['sideways']" in bad.stderr
    empty = run("--table-only", "--results", str(tmp_path / "r"))
    assert empty.returncode == 2 and "holds no finished unit" in empty.stderr
    assert not (tmp_path / "w").exists()


def test_an_empty_results_directory_makes_an_empty_table(tmp_path):
    assert write_table(tmp_path / "nothing")["per_fold"] == []
