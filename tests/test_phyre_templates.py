"""The ``phyre`` task set (issue 14: tier B rebuilt from PHYRE's task scripts) against the facts
docs/template_fidelity.md records from running PHYRE's own scripts: its candidate order, what its
templates build, and the scenes of the templates where no geometric difference was found."""
import hashlib
import itertools

import numpy as np
import pytest

from phyre_bench.creator import CONVENTIONS, SearchParams, Skip, Template
from phyre_bench.taskset import buildable_candidates
from phyre_bench.templates import TEMPLATES as SHIPPED
from phyre_bench.templates_phyre import TEMPLATES as PHYRE

pytestmark = pytest.mark.fast

# Our name of each parameter of the two templates where no geometric difference was found.
SHIPPED_NAMES = {
    "00009": {"obstacle_x": "platform_x", "obstacle_width": "platform_width",
              "bar_scale": "bar_length", "platform_y": "platform_y"},
    "00017": {"bar_height": "bar_height", "bar_x": "bar_x", "ball_size": "ball_scale",
              "ramp_size": "ramp_length"},
}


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


def test_candidates_come_in_phyres_order():
    # PHYRE: the product over the sorted names, its indices sorted by the md5 of str(index).
    grids = {"b": [1, 2, 3], "a": [10, 20], "c": [7, 8]}
    template = Template("99999", lambda C, **_: None, grids, SearchParams(), CONVENTIONS["phyre"])
    product = list(itertools.product(grids["a"], grids["b"], grids["c"]))
    order = sorted(range(len(product)), key=lambda i: hashlib.md5(str(i).encode()).hexdigest())
    assert [tuple(c[n] for n in "abc") for c in template.candidates()] == \
        [product[i] for i in order]
    shipped = Template("99999", lambda C, **_: None, grids, SearchParams())
    assert shipped.candidates() != template.candidates()  # the shipped set's own order


def test_00000_builds_what_phyres_script_builds():
    # PHYRE's edge-gap and scene-edge skips, run on PHYRE's grid: 4,690 of 16,245; the shipped
    # template's centre-distance and out-of-scene skips keep 5,985.
    assert len(PHYRE["00000"].candidates()) == 16245
    assert _builds(PHYRE["00000"]) == 4690
    assert _builds(SHIPPED["00000"]) == 5985


@pytest.mark.parametrize("template_id, in_common", [("00009", 780), ("00017", 56)])
def test_the_search_window_shares_with_the_shipped_one_what_phyres_does(template_id, in_common):
    # The window PHYRE evaluates (its first max_search buildable candidates) had 780 of 1,000
    # (00009) and 56 of 200 (00017) combinations in common with the shipped set's window.
    window = PHYRE[template_id].search.max_search
    ours = {_key(params, SHIPPED_NAMES[template_id])
            for _, params, _ in buildable_candidates(PHYRE[template_id], window)}
    shipped = {_key(params) for _, params, _ in buildable_candidates(SHIPPED[template_id], window)}
    assert len(ours) == len(shipped) == window
    assert len(ours & shipped) == in_common


@pytest.mark.parametrize("template_id", sorted(SHIPPED_NAMES))
def test_scenes_equal_the_shipped_ones_where_no_difference_was_found(template_id):
    names = SHIPPED_NAMES[template_id]
    for _, params, task in buildable_candidates(PHYRE[template_id], 200):
        shipped = SHIPPED[template_id].make({names[k]: v for k, v in params.items()})
        assert task.goal == shipped.goal
        assert [(o.shape, o.dynamic, o.color) for o in task.objects] == \
            [(o.shape, o.dynamic, o.color) for o in shipped.objects]
        np.testing.assert_allclose([(o.scale, o.x, o.y, o.angle) for o in task.objects],
                                   [(o.scale, o.x, o.y, o.angle) for o in shipped.objects],
                                   atol=1e-9)
