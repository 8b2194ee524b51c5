"""The ``phyre`` task set (issue 14: tier B rebuilt from PHYRE's task scripts) against the facts
docs/template_fidelity.md records from running PHYRE's own scripts: its candidate order, what its
templates build, and the scenes of the templates where no geometric difference was found."""
import collections
import hashlib
import itertools

import numpy as np
import pytest

from phyre_bench.creator import CONVENTIONS, SearchParams, Skip, Template
from phyre_bench.taskset import buildable_candidates
from phyre_bench.templates_phyre import TEMPLATES as PHYRE
from phyre_bench.templates_spec import TEMPLATES as SPEC

pytestmark = pytest.mark.slow  # builds every candidate of 17 templates (65,536 of 00019)

# What PHYRE's own task scripts build on their grids (docs/template_fidelity.md, from running them).
PHYRE_BUILDS = {"00000": 4690, "00001": 1848, "00002": 245, "00003": 320, "00004": 4320,
                "00005": 315, "00006": 448, "00007": 360, "00008": 636, "00009": 1280,
                "00010": 540, "00011": 9040, "00012": 1000, "00013": 300, "00014": 640,
                "00015": 500, "00016": 900, "00017": 625, "00018": 1242, "00019": 65536,
                "00020": 200, "00021": 126, "00022": 30300, "00023": 7020, "00024": 696}
# The spec set's name of each of PHYRE's parameters, where they differ.
SPEC_NAMES = {
    "00000": {},
    "00002": {"obstacle_width": "width", "obstacle_x": "x", "obstacle_y": "y"},
    "00009": {"obstacle_x": "platform_x", "obstacle_width": "platform_width",
              "bar_scale": "bar_length"},
    "00011": {"angle_left": "right_angle", "angle_right": "left_angle",
              "length_left": "left_length"},
    "00004": {"bar_y": "shelf_y", "bar_center": "fulcrum_x", "bar_scale": "beam_length"},
    "00017": {"ball_size": "ball_scale", "ramp_size": "ramp_length"},
    "00018": {"bar_y": "shelf_y", "bottom_jar_scale": "jar_scale", "bottom_jar_x": "jar_x",
              "right_diag_angle": "bar_angle", "bar_offset": "shelf_offset"},
    "00019": {"lower_ball_y": "lower_y"},
    "00022": {"jar_position": "jar_x", "angle": "ramp_angle", "shift_right": "obstacle_shift"},
    "00023": {"step_diff": "height_diff", "step_base": "base", "left_side": "step_x"},
}
# How many of the candidates in PHYRE's search window (its first max_search buildable ones) are
# also in the spec set's window.
WINDOW_IN_COMMON = {"00000": 7, "00002": 163, "00004": 238, "00009": 780, "00011": 107,
                    "00017": 56, "00018": 33, "00019": 20, "00022": 22, "00023": 104}


def _builds(template: Template) -> int:
    count = 0
    for params in template.candidates():
        try:
            template.make(params)
            count += 1
        except Skip:
            pass
    return count


def _key(params: dict, names: dict | None = None) -> tuple:
    return tuple(sorted(((names or {}).get(k, k), round(float(v), 12)) for k, v in params.items()))


def test_every_template_of_tier_b_is_in_the_set():
    assert sorted(PHYRE) == sorted(SPEC) == [f"{i:05d}" for i in range(25)]
    assert sorted(PHYRE_BUILDS) == sorted(PHYRE)


def test_candidates_come_in_phyres_order():
    # PHYRE: the product over the sorted names, its indices sorted by the md5 of str(index).
    grids = {"b": [1, 2, 3], "a": [10, 20], "c": [7, 8]}
    template = Template("99999", lambda C, **_: None, grids, SearchParams(), CONVENTIONS["phyre"])
    product = list(itertools.product(grids["a"], grids["b"], grids["c"]))
    order = sorted(range(len(product)), key=lambda i: hashlib.md5(str(i).encode()).hexdigest())
    assert [tuple(c[n] for n in "abc") for c in template.candidates()] == \
        [product[i] for i in order]
    spec = Template("99999", lambda C, **_: None, grids, SearchParams())
    assert spec.candidates() != template.candidates()  # the spec set's own order


@pytest.mark.parametrize("template_id", sorted(PHYRE_BUILDS))
def test_each_template_builds_what_phyres_script_builds(template_id):
    assert _builds(PHYRE[template_id]) == PHYRE_BUILDS[template_id]


def test_the_spec_templates_build_what_the_harness_found():
    # The other side of the same comparison: 00000's centre-distance rule keeps 5,985, and 00011
    # builds all 10,000 combinations, 190 of which the overlap rule then rejects.
    assert _builds(SPEC["00000"]) == 5985
    assert _builds(SPEC["00011"]) == 10000
    assert len(list(buildable_candidates(SPEC["00011"]))) == 9810


@pytest.mark.parametrize("template_id", sorted(WINDOW_IN_COMMON))
def test_the_search_window_shares_with_the_spec_one_what_phyres_does(template_id):
    window = PHYRE[template_id].search.max_search
    ours = {_key(params, SPEC_NAMES[template_id])
            for _, params, _ in buildable_candidates(PHYRE[template_id], window)}
    spec = {_key(params) for _, params, _ in buildable_candidates(SPEC[template_id], window)}
    assert len(ours) == len(spec) == window
    assert len(ours & spec) == WINDOW_IN_COMMON[template_id]


@pytest.mark.parametrize("template_id", ["00009", "00017"])
def test_scenes_equal_the_spec_ones_where_no_difference_was_found(template_id):
    names = SPEC_NAMES[template_id]
    for _, params, task in buildable_candidates(PHYRE[template_id], 200):
        spec = SPEC[template_id].make({names.get(k, k): v for k, v in params.items()})
        assert task.goal == spec.goal
        assert [(o.shape, o.dynamic, o.color) for o in task.objects] == \
            [(o.shape, o.dynamic, o.color) for o in spec.objects]
        np.testing.assert_allclose([(o.scale, o.x, o.y, o.angle % (2 * np.pi)) for o in task.objects],
                                   [(o.scale, o.x, o.y, o.angle % (2 * np.pi)) for o in spec.objects],
                                   atol=1e-9)


def test_bodies_turned_after_placing_them_turn_about_their_origin():
    # PHYRE sets an angle after placing a body, turning it about its origin: 00006's upside-down
    # jar then spans 170.7-209.1 px in height, and 00008's first step pokes 0.15 px past the left
    # edge (placed at 0, then tilted).
    _, _, task = next(buildable_candidates(PHYRE["00006"]))
    jar = task.objects[task.goal[1]]
    assert (round(jar.bottom, 1), round(jar.top, 1)) == (170.7, 209.1)
    _, _, task = next(buildable_candidates(PHYRE["00008"]))
    assert round(task.objects[0].left, 2) == -0.15


def test_plinko_draws_its_pegs_as_phyres_generator_does():
    # Over PHYRE's 1,000 seeds of 00012: 16-32 pegs per task, their centres 4.8-214.7 px high.
    counts, heights = [], []
    for _, _, task in buildable_candidates(PHYRE["00012"]):
        pegs = [o for o in task.objects if o.shape == "ball" and not o.dynamic]
        counts.append(len(pegs))
        heights += [o.y for o in pegs]
    assert (min(counts), max(counts)) == (16, 32)
    assert (round(min(heights), 1), round(max(heights), 1)) == (4.8, 214.7)


def test_branching_pegs_grow_as_phyres_chains_do():
    # Over PHYRE's 300 seeds of 00013: 32-60 pegs per task, 1-18 of them exact repeats of an
    # earlier peg (median 9; a chain that jumps back repeats the peg it jumps to), none higher than
    # 168 px.
    counts, repeats, highest = [], [], 0.0
    for _, _, task in buildable_candidates(PHYRE["00013"]):
        pegs = [(o.x, o.y) for o in task.objects if o.shape == "ball" and not o.dynamic]
        counts.append(len(pegs))
        repeats.append(sum(n - 1 for n in collections.Counter(pegs).values()))
        highest = max(highest, max(y for _, y in pegs))
    assert (min(counts), max(counts)) == (32, 60)
    assert (min(repeats), max(repeats), float(np.median(repeats))) == (1, 18, 9.0)
    assert round(highest) == 168


def _fake_evaluation(template, number, params, pool):
    """Every candidate passes, each solved by its own pool action (so diversity keeps any 100)."""
    from phyre_bench.selection import CandidateStats, _jsonable
    return CandidateStats(number, _jsonable(params), attempts=3, solves=3, stable_solves=3,
                          solved_pool_indices=[number], verdict="GOOD_STABLE")


def test_the_phyre_set_is_selected_in_phyres_window(tmp_path, monkeypatch):
    # PHYRE looks at exactly the first max_search buildable candidates and filters all that pass
    # for diversity; the spec set stops once 150 pass.
    from phyre_bench import selection
    monkeypatch.setattr(selection, "evaluate_candidate", _fake_evaluation)  # forked workers too
    for task_set, evaluated in (("phyre", 1000), ("spec", 150)):
        out = selection.select_template("00009", workers=1, progress=False, task_set=task_set,
                                        out_dir=tmp_path / task_set)
        records = selection.read_selection("00009", tmp_path / task_set)
        assert len(records) == evaluated
        assert sum(r["selected"] for r in records) == 100 and out.exists()
    window = [n for n, _, _ in buildable_candidates(PHYRE["00009"], 1000)]
    assert sorted(r["number"] for r in selection.read_selection("00009", tmp_path / "phyre")) == \
        window


def _every_third_passes(template, number, params, pool):
    stats = _fake_evaluation(template, number, params, pool)
    if number % 3:
        stats.verdict = "REJECTED"
    return stats


def test_a_window_that_passes_too_few_grows_in_candidate_order(tmp_path, monkeypatch):
    # 00018's window is 200 candidates; with a third passing, it holds 67 tasks. The window grows
    # by the 33 still needed at that rate (99 candidates), to the first 299, which hold 100.
    from phyre_bench import selection
    monkeypatch.setattr(selection, "evaluate_candidate", _every_third_passes)
    out = selection.select_template("00018", workers=1, progress=False, task_set="phyre",
                                    out_dir=tmp_path)
    records = selection.read_selection("00018", tmp_path)
    assert [r["number"] for r in records] == \
        [n for n, _, _ in buildable_candidates(PHYRE["00018"], 299)]
    assert sum(r["selected"] for r in records) == 100 and out.exists()
    assert selection.selection_summary("phyre", tmp_path) == [
        {"template": "00018", "window": 200, "budget": 2000, "evaluated": 299, "passed": 100,
         "selected": 100}]


def test_a_grid_that_passes_fewer_than_a_hundred_keeps_all_that_pass(tmp_path, monkeypatch):
    # 00021's grid builds 126 candidates; with a third passing, 42 pass, and all are kept.
    from phyre_bench import selection
    monkeypatch.setattr(selection, "evaluate_candidate", _every_third_passes)
    selection.select_template("00021", workers=1, progress=False, task_set="phyre",
                              out_dir=tmp_path)
    records = selection.read_selection("00021", tmp_path)
    assert len(records) == 126 and sum(r["selected"] for r in records) == 42
    assert all(r["selected"] == (r["verdict"] in selection.ACCEPTED) for r in records)


def test_a_script_that_asks_for_nothing_takes_the_first_hundred(tmp_path):
    # PHYRE's 00001 and 00020 declare no search settings: their tasks are the window's first 100.
    from phyre_bench import selection
    for template_id in ("00001", "00020"):
        selection.select_template(template_id, progress=False, task_set="phyre",
                                  out_dir=tmp_path)
        records = selection.read_selection(template_id, tmp_path)
        first = [n for n, _, _ in buildable_candidates(PHYRE[template_id], 100)]
        assert [r["number"] for r in records] == first
        assert all(r["selected"] and r["verdict"] == selection.UNCHECKED for r in records)


def test_the_phyre_task_file_holds_the_selected_candidates_as_built():
    # Every task of data/tasksets/phyre/tasks.json.gz is a candidate its template's selection file
    # marks selected, rebuilt from its parameters to the same scene.
    from phyre_bench.constants import task_set_dir
    from phyre_bench.selection import read_selection, selection_dir
    from phyre_bench.taskset import build_candidate, load_tasks
    tasks = load_tasks(task_set_dir("phyre") / "tasks.json.gz")
    by_template = collections.defaultdict(list)
    for task_id, task in tasks.items():
        by_template[task.template_id].append(task)
    for template_id, chosen in by_template.items():
        selected = {r["number"] for r in read_selection(template_id, selection_dir("phyre"))
                    if r["selected"]}
        assert {int(t.task_id.split(":")[1]) for t in chosen} == selected
        for task in chosen:
            rebuilt = build_candidate(PHYRE[template_id], task.params, task.task_id)
            assert rebuilt.to_dict()["objects"] == task.to_dict()["objects"]
