"""`phyre-ros study` and `phyre-ros report` on a small study of agents that need no training, run
through the real node graph: the report must be built from the runs' own numbers."""
import json

import pytest

from phyre_bench.figures import cut
from phyre_bench.taskset import load_tasks
from phyre_ros.report import build_report
from phyre_ros.study import Agent, StudyConfig, run_study

pytestmark = pytest.mark.slow  # a study through the real graph


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    agents = (Agent("oracle", "oracle", "touch", 1, (0, 10)),
              Agent("dqn", "static", "touch", 1, (0,), k=20))  # its own K, above the study's
    config = StudyConfig(test_tasks=25, k=10)
    log = run_study(config, out, agents)
    return out, log


def test_the_study_runs_each_agent_once_and_resumes_without_rerunning(study):
    out, log = study
    assert set(log["stages"]) == {"evaluate oracle", "evaluate dqn"}
    for tau_prime in (0, 10):
        report = json.loads((out / "evals" / "oracle" / f"tau_prime_{tau_prime}" / "report.json")
                            .read_text())
        templates = {t.split(":")[0] for t in load_tasks()}
        assert report["config"]["tau_prime"] == tau_prime and report["num_tasks"] == len(templates)
    dqn = json.loads((out / "evals" / "dqn" / "report.json").read_text())
    assert dqn["config"]["k"] == 20 and report["config"]["k"] == 10
    again = run_study(StudyConfig(test_tasks=25, k=10), out, (
        Agent("oracle", "oracle", "touch", 1, (0, 10)),))
    assert again["stages"] == log["stages"]  # nothing ran again


def _study_minutes(out):
    return {k: v / 60 for k, v in json.loads((out / "study.json").read_text())["stages"].items()}


def test_the_report_reproduces_the_runs_numbers(study, tmp_path):
    out, _ = study
    summary = build_report([out], tmp_path)
    (entry,) = summary["studies"]
    oracle10 = json.loads((out / "evals" / "oracle" / "tau_prime_10" / "report.json").read_text())
    assert entry["auccess_vs_tau_prime"]["oracle"][10] == pytest.approx(100 * oracle10["auccess"])
    assert entry["table1"]["OPTIMAL(1000)"][0] >= entry["table1"]["RAND"][0]
    # the cap of ranking the study's K actions, as the search node computes it
    assert entry["table1"]["OPTIMAL(10)"][0] == pytest.approx(100 * oracle10["optimal_auccess"])
    assert entry["fpa"]["oracle"]["mean"] == pytest.approx(100.0)  # the simulator is exact
    gain, low, high = entry["gain_tau_prime_10"]["oracle"]
    oracle0 = json.loads((out / "evals" / "oracle" / "tau_prime_0" / "report.json").read_text())
    assert gain == pytest.approx(100 * (oracle10["auccess"] - oracle0["auccess"]))
    assert low <= gain <= high
    text = (tmp_path / "results.md").read_text()
    assert "Table 1" in text and "| DQN (K=20) |" in text
    minutes = _study_minutes(out)
    assert f"| evaluate oracle | {cut(minutes['evaluate oracle'], 1)} |" in text  # cut, as printed
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["fig2_simulator_within_fold0.png", "fig4_fpa_within_fold0.png",
                    "fig5_template_gain_within_fold0.png"]


def test_models_trained_per_tau_prime_are_reported_as_one_agent():
    from phyre_ros.report import merge_per_tau
    runs = {"dec_joint_tau0": {0: "r0"}, "dec_joint_tau10": {10: "r10"}, "oracle": {0: "o"}}
    assert merge_per_tau(runs) == {"dec_joint_per_tau": {0: "r0", 10: "r10"}, "oracle": {0: "o"}}
    assert merge_per_tau({"oracle": {0: "o"}}) == {"oracle": {0: "o"}}


def test_agents_name_the_models_they_need():
    from phyre_ros.study import AGENTS, needed_models, pick_agents
    assert needed_models(pick_agents("dqn,dec_joint")) == ("dqn", "dec_joint")
    assert needed_models(pick_agents("in_tx_cls")) == ("in", "tx_cls")
    assert set(needed_models(AGENTS)) == {"dqn", "dec_joint", "conv3d_pixel", "dec", "stn", "in",
                                          "tx", "tx_cls", "dec_joint_tau0", "dec_joint_tau10"}
    assert needed_models(pick_agents("dec_joint_tau10")) == ("dec_joint_tau10",)
    with pytest.raises(ValueError, match="unknown agents"):
        pick_agents("dqn,nope")


def test_models_trained_per_tau_prime_differ_from_the_preset_only_in_tau_prime():
    from phyre_ros.study import train_config
    sweep, fixed = (train_config(run, StudyConfig()) for run in ("dec_joint", "dec_joint_tau10"))
    assert fixed.model == "dec_joint" and sweep.model_args["tau_prime"] < 0
    assert fixed.model_args == {**sweep.model_args, "tau_prime": 10}
    assert fixed.data_config() == sweep.data_config()  # the same training data


def test_the_study_builds_data_once_and_trains_each_missing_model(tmp_path, monkeypatch):
    import phyre_learning.dataset
    import phyre_learning.training
    built, trained = [], []
    monkeypatch.setattr(phyre_learning.dataset, "build", built.append)
    monkeypatch.setattr(phyre_learning.training, "train",
                        lambda learner, config, out, device: trained.append((config, out.name,
                                                                            device)))
    log = run_study(StudyConfig(), tmp_path, agents=(), models=("dec_joint", "dec_joint_tau10"),
                    device="cpu")
    assert len(built) == 1  # both read the same training data
    assert [(c.model, c.model_args["tau_prime"], name, device)
            for c, name, device in trained] == [("dec_joint", -1, "dec_joint", "cpu"),
                                                ("dec_joint", 10, "dec_joint_tau10", "cpu")]
    assert {"train dec_joint", "train dec_joint_tau10"} <= set(log["stages"])


def test_both_setups_test_as_many_tasks_spread_over_their_test_templates():
    assert StudyConfig("ball_within_template", test_tasks=100).tasks_per_template() == 4
    assert StudyConfig("ball_cross_template", test_tasks=100).tasks_per_template() == 20
    assert StudyConfig("ball_cross_template", test_tasks=0).tasks_per_template() == 0  # all


def test_an_evaluation_of_other_tasks_or_k_is_run_again(tmp_path):
    from phyre_ros.study import _evaluated
    report = tmp_path / "report.json"
    assert not _evaluated(report, 4, 100)
    report.write_text(json.dumps({"config": {"tasks_per_template": 4, "k": 100}}))
    assert _evaluated(report, 4, 100)
    assert not _evaluated(report, 20, 100) and not _evaluated(report, 4, 1000)


def test_the_gain_interval_is_paired_over_tasks():
    from phyre_ros.report import gain_interval
    solved_first, unsolved = [1], [-1] * 100  # attempt lists: SOLVED at once / never (NOT_SOLVED)
    before = {f"t{i}": unsolved for i in range(20)}
    after_all = {t: solved_first for t in before}
    assert gain_interval(before, after_all) == pytest.approx((100.0, 100.0, 100.0))
    after_half = {t: solved_first if i % 2 else unsolved for i, t in enumerate(sorted(before))}
    gain, low, high = gain_interval(before, after_half)
    assert gain == pytest.approx(50.0) and 20 < low < 50 < high < 80
    assert gain_interval(before, before) == (0.0, 0.0, 0.0)
