"""00010: the green ball touches the purple bar. Two long static bars (length 1.0) form a valley: the
purple right arm rises at 10–50°, the black left arm is 75–105° steeper the other way, and both are
shifted up together so the valley bottom rests on the floor. A tilted gray jar (scale .2) stands on
the left arm, as high up as the offset from the top/left edges allows, with the green ball at its
centre; get the ball out of the jar and onto the purple arm. The static helper bar is our choice of
a short stopper across the left arm just below the jar, so the jar stays up there; left arms that
would lean past vertical are skipped.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template
from phyre_bench.shapes import BAR_THICKNESS, jar_dimensions

JAR_SCALE = 0.2
BALL_SCALE = 0.08
STOPPER_SCALE = 0.07


def _place_origin(obj, x, y):
    """Move ``obj`` so that its body origin is at (x, y)."""
    obj.set(center_x=obj.center_x + x - obj.x, center_y=obj.center_y + y - obj.y)


@template("00010", SearchParams(exclude_trivial=True, diversify=True, max_search=540),
          right_angle=np.linspace(10, 50, 6), junction_x=np.linspace(0.2, 0.6, 6),
          relative_angle=np.linspace(75, 105, 5), jar_offset=[15, 25, 35])
def build(C, right_angle, junction_x, relative_angle, jar_offset):
    phi = relative_angle - right_angle  # the left arm falls at phi degrees towards the junction
    if phi >= 90:
        raise Skip("the left arm would lean past vertical")
    half = C.width / 2  # both arms have length 1.0
    th, ph = math.radians(right_angle), math.radians(phi)
    jx = junction_x * C.width
    right = C.add("static bar", 1.0, angle=right_angle)
    _place_origin(right, jx + half * math.cos(th), half * math.sin(th))
    left = C.add("static bar", 1.0, angle=-phi)
    _place_origin(left, jx - half * math.cos(ph), half * math.sin(ph))
    lift = -min(left.bottom, right.bottom)  # valley bottom on the floor
    right.set(bottom=right.bottom + lift)
    left.set(bottom=left.bottom + lift)
    jy = lift

    # Frame of the left arm: u up the slope, n the outward normal of its top surface.
    u = np.array([-math.cos(ph), math.sin(ph)])
    n = np.array([math.sin(ph), math.cos(ph)])
    surface0 = np.array([jx, jy]) + BAR_THICKNESS / 2 * n
    height, top_w, base_w, wall = jar_dimensions(JAR_SCALE)

    jar = C.add("dynamic jar", JAR_SCALE, angle=-phi)
    stopper = C.add("static bar", STOPPER_SCALE, angle=90 - phi)
    stop_len = STOPPER_SCALE * C.width
    # Distance from the jar axis to where the stopper touches the flared lower wall.
    flare = (top_w - base_w) / 2 * stop_len / height
    stop_dist = base_w / 2 + flare + BAR_THICKNESS / 2 + 0.5

    def put(s):
        base = surface0 + s * u
        _place_origin(jar, *(base + (wall / 2 + 0.3) * n))
        _place_origin(stopper, *(base - stop_dist * u + stop_len / 2 * n))

    # As high up the arm as allowed: jar top <= H - offset and jar left >= offset.
    put(0.0)
    s = min((C.height - jar_offset - jar.top) / u[1], (jar.left - jar_offset) / -u[0])
    if s <= stop_dist:
        raise Skip("no room for the jar on the left arm")
    put(s)
    ball = C.add("dynamic ball", BALL_SCALE, right=jar.right, bottom=jar.bottom,
                 center_x=jar.center_x, center_y=jar.center_y)
    C.set_goal(ball, right)
