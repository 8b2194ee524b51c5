"""00016: the green ball touches the purple bar (a small floor target). The floor is three pieces with
a purple target (10 % of the width) centred at x .35–.65, a short vertical blocker just left of it
and a stack of five short gray planks topped by a gray post just right of it. On the left, a static
launch ramp falls at 30–50° to a lower end at 30 % height and ends in a 10° kicker; the green ball
(radius 5–12 px) rests in the pocket between ramp and kicker with a gray ball of half its radius
above it on the ramp. Two static shield bars run parallel to the ramp above it, uphill of the
balls, and a static -30° deflector hangs over the stack. Our choices: `buffer` is the gap between
the kicker's end and the blocker; planks and post are dynamic; sizes of the small parts are ours.
"""
import math

import numpy as np

from phyre_bench.creator import SearchParams, Skip, template
from phyre_bench.shapes import BAR_THICKNESS

TARGET_WIDTH = 0.1
RAMP_LENGTH = 0.6
KICKER_LENGTH = 0.06
KICKER_ANGLE = 10.0
BLOCKER_LENGTH = 0.1
PLANK_LENGTH = 0.07
POST_LENGTH = 0.1
SHIELD_LENGTH = 0.25
DEFLECTOR_LENGTH = 0.2


def _ball_scale(radius):
    """Ball scale for a radius in px (scale = diameter / 256; the built radius is int(r) + 0.5)."""
    return radius / 128 + 1e-9


@template("00016", SearchParams(exclude_trivial=True, diversify=True, max_search=900),
          target_position=np.linspace(0.35, 0.65, 10), radius=np.linspace(5, 12, 5),
          buffer=[0.0, 0.05, 0.1], ramp_angle=np.linspace(30, 50, 6))
def build(C, target_position, radius, buffer, ramp_angle):
    W, H, t = C.width, C.height, BAR_THICKNESS
    target_w = TARGET_WIDTH * W
    if 2 * radius >= target_w:
        raise Skip("the ball must be narrower than the target")
    t_left = target_position * W - target_w / 2
    t_right = t_left + target_w
    C.add("static bar", t_left / W, left=0, bottom=0)
    target = C.add("static bar", TARGET_WIDTH, left=t_left, bottom=0)
    C.add("static bar", (W - t_right) / W, left=t_right, bottom=0)
    blocker = C.add("static bar", BLOCKER_LENGTH, angle=90, right=t_left, bottom=t)
    below = t
    for _ in range(5):
        plank = C.add("dynamic bar", PLANK_LENGTH, left=t_right + 0.5, bottom=below)
        below = plank.top
    C.add("dynamic bar", POST_LENGTH, angle=90, center_x=plank.center_x, bottom=below)

    # Ramp (falling to the right) and kicker (rising to the right) meet at the pocket corner P,
    # taken on the bars' centre lines; the kicker's end is `buffer` left of the blocker.
    a, k = math.radians(ramp_angle), math.radians(KICKER_ANGLE)
    kick_len = KICKER_LENGTH * W
    pocket_y = 0.3 * H
    pocket_x = blocker.left - buffer * W - kick_len * math.cos(k)
    P = np.array([pocket_x, pocket_y])
    up_ramp = np.array([-math.cos(a), math.sin(a)])  # from P up the ramp
    ramp_n = np.array([math.sin(a), math.cos(a)])  # ramp's upper normal
    kick_dir = np.array([math.cos(k), math.sin(k)])
    ramp_len = RAMP_LENGTH * W
    ramp = C.add("static bar", RAMP_LENGTH, angle=-ramp_angle)
    ramp.set(center_x=(P + up_ramp * ramp_len / 2)[0], center_y=(P + up_ramp * ramp_len / 2)[1])
    kicker = C.add("static bar", KICKER_LENGTH, angle=KICKER_ANGLE)
    kicker.set(center_x=(P + kick_dir * kick_len / 2)[0], center_y=(P + kick_dir * kick_len / 2)[1])

    green_scale, gray_scale = _ball_scale(radius), _ball_scale(radius / 2)
    r1 = int(green_scale * W / 2) + 0.5
    r2 = int(gray_scale * W / 2) + 0.5
    # Green ball: tangent to both upper faces, i.e. `off` from both centre lines; by symmetry it
    # sits s = off * tan((a + k) / 2) along each of them from P.
    off = r1 + t / 2 + 0.05
    s = off * math.tan((a + k) / 2)
    if s > kick_len:
        raise Skip("the ball does not fit in the pocket")
    green_c = P + s * up_ramp + off * ramp_n
    # Gray ball on the ramp, just touching the green ball from uphill.
    off2 = r2 + t / 2 + 0.05
    along = math.sqrt((r1 + r2 + 0.1) ** 2 - (off - off2) ** 2)
    gray_c = green_c + along * up_ramp - (off - off2) * ramp_n

    # Two shields parallel to the ramp, above it; their lower ends are right above the green
    # ball's centre, so the way out over the kicker stays open.
    gap1 = 4 * r1 + 8
    for gap in (gap1, gap1 + 28):
        base = P + (t + gap) * ramp_n
        base = base + up_ramp * (base[0] - green_c[0]) / math.cos(a)
        centre = base + up_ramp * (SHIELD_LENGTH * W / 2)
        C.add("static bar", SHIELD_LENGTH, angle=-ramp_angle, center_x=centre[0],
              center_y=centre[1])
    C.add("static bar", DEFLECTOR_LENGTH, angle=-30, left=t_right, center_y=0.45 * H)

    green = C.add("dynamic ball", green_scale, center_x=green_c[0], center_y=green_c[1])
    C.add("dynamic ball", gray_scale, center_x=gray_c[0], center_y=gray_c[1])
    C.set_goal(green, target)
