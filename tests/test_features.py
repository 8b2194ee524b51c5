"""The 14-float featurisation (spec §6.1) and the renderer (spec §6.2)."""
import math

import numpy as np
import pytest

from phyre_bench import shapes
from phyre_bench.world import initial_frame, simulate


def jar_scene(C):
    floor = C.add("static bar", 1.0, left=0, bottom=0)
    jar = C.add("dynamic jar", 0.3, center_x=80, bottom=floor.top)
    bar = C.add("static bar", 0.2, angle=-30, center_x=200, center_y=150)
    C.set_goal(jar, floor)
    return floor, jar, bar


def test_feature_fields(make_task):
    task = make_task(jar_scene)
    result = simulate(task, [0.6, 0.9, 0.1], features=True, max_steps=1)
    f = result.features[0]
    assert f.shape == (4, 14)  # three scene objects, then the red ball last
    floor, jar, bar, red = f
    # shape one-hot: ball, bar, jar, sticks; colour one-hot: red, green, blue, purple, gray, black
    np.testing.assert_array_equal(floor[4:], [0, 1, 0, 0, 0, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(jar[4:], [0, 0, 1, 0, 0, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(bar[4:], [0, 1, 0, 0, 0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(red[4:], [1, 0, 0, 0, 1, 0, 0, 0, 0, 0])
    assert bar[2] == pytest.approx((-math.pi / 6) % (2 * math.pi) / (2 * math.pi))
    assert bar[3] == pytest.approx(math.hypot(0.2 * 256, 256 / 50) / 256)
    assert red[3] == pytest.approx(2 * round(2 + 0.1 * 30) / 256)
    assert red[0] == pytest.approx(int(0.6 * 255) / 256, abs=1e-3)
    # The jar's position is its centre of mass, above its base centre.
    geom = shapes.jar(0.3)
    com_y = task.objects[1].y + shapes.centre_of_mass(geom)[1]
    assert jar[1] * 256 == pytest.approx(com_y, abs=0.05)
    assert jar[1] * 256 > task.objects[1].y + 10
    h, w, base, t = shapes.jar_dimensions(0.3)
    assert jar[3] * 256 == pytest.approx(math.hypot((w - base) / 2 + base, h))


def test_render_codes_and_orientation(make_task):
    task = make_task(jar_scene)
    frame = initial_frame(task, [0.6, 0.9, 0.1])
    assert frame.dtype == np.uint8 and frame.shape == (256, 256)
    assert set(np.unique(frame)) == {0, 1, 2, 4, 6}
    # Row 0 is the floor: the purple floor occupies the lowest rows.
    assert (frame[0:5] == 4).all() and (frame[250:] != 4).all()
    # The red ball: centre (153, 229), radius 5 -> a disc of about pi r^2 pixels, no antialiasing.
    red = np.argwhere(frame == 1)
    assert abs(len(red) - math.pi * 25) < 12
    assert red[:, 0].mean() == pytest.approx(229 - 0.5, abs=0.6)


def test_circle_rasterisation_rule():
    from phyre_bench.render import Canvas
    canvas = Canvas()
    canvas.draw([("circle", np.array([10.0, 10.0]), 2.5)], 3)
    ys, xs = np.nonzero(canvas.image)
    # centre moved by -0.5 px: pixels with (x-9.5)^2 + (y-9.5)^2 <= 6.25
    expected = {(y, x) for y in range(20) for x in range(20)
                if (x - 9.5) ** 2 + (y - 9.5) ** 2 <= 6.25}
    assert set(zip(ys, xs)) == expected
