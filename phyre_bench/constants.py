"""World constants of PHYRE, restated for our pymunk engine (spec §1.2, §1.4, §2, §3.1).

We work in pixel units throughout: 256 px scene, y up, gravity 9.8 m/s² at 6 px/m.
"""
import math
import os
from pathlib import Path

SCENE_SIZE = 256
PIXELS_PER_METER = 6.0
GRAVITY = -9.8 * PIXELS_PER_METER  # -58.8 px/s²
FPS = 60
DT = 1.0 / FPS
MAX_STEPS = 1000
MAX_FRAMES = MAX_STEPS // FPS + 1  # 17 frames at 1 fps cover a whole run
STEPS_FOR_SOLUTION = 3 * FPS  # goal must hold 180 consecutive steps
DEFAULT_STRIDE = FPS  # one frame per simulated second

DENSITY = 0.25
FRICTION = 0.5
RESTITUTION = 0.2
ANGULAR_DAMPING = 0.01  # Box2D: w <- w / (1 + dt * 0.01) each step
SOLVER_ITERATIONS = 15  # Box2D used 15 velocity + 20 position iterations
WALL_THICKNESS = 5.0
BALL_TOUCH_THRESHOLD = 0.1  # px, two-circle goals: centre distance < r1 + r2 + 0.1

# Chipmunk multiplies the two shapes' friction and elasticity; Box2D takes sqrt(f1*f2) and
# max(e1, e2). Giving every shape the square roots makes every contact 0.5 / 0.2 as in PHYRE.
SHAPE_FRICTION = math.sqrt(FRICTION)
SHAPE_ELASTICITY = math.sqrt(RESTITUTION)

# Colour codes (PHYRE's enum) and display RGB.
WHITE, RED, GREEN, BLUE, PURPLE, GRAY, BLACK = range(7)
NUM_COLORS = 7
COLOR_NAMES = ("white", "red", "green", "blue", "purple", "gray", "black")
COLOR_RGB = (
    (0xFF, 0xFF, 0xFF),
    (0xF3, 0x4F, 0x46),
    (0x6B, 0xCE, 0xBB),
    (0x18, 0x77, 0xF2),
    (0x4B, 0x4A, 0xA4),
    (0xB9, 0xCA, 0xD2),
    (0x00, 0x00, 0x00),
)

# Shape types in featurisation order (spec §6.1 one-hot 4..7).
SHAPES = ("ball", "bar", "jar", "standingsticks")

# Tier-B action mapping (spec §3.1).
MIN_RADIUS = 2.0
MAX_RADIUS = SCENE_SIZE // 8  # 32 px

# Simulation statuses, with PHYRE's numeric values.
SOLVED, NOT_SOLVED, INVALID = 1, -1, 0
STATUS_NAMES = {SOLVED: "SOLVED", NOT_SOLVED: "NOT_SOLVED", INVALID: "INVALID"}

FEATURE_SIZE = 14

# The seed paper's τ′ sweep: seconds of rollout an agent may look ahead (Fig. 2, 3).
TAU_PRIME_SWEEP = (0, 1, 2, 3, 5, 7, 10)

# The shipped data (task sets, action caches), named here so that modules which only name the
# files (a training config's default cache) need not import the simulator to do so.
DATA_DIR = Path(__file__).resolve().parent.parent / "data"
# The task sets, each in data/tasksets/NAME/: "phyre" (tier B rebuilt from PHYRE's task scripts
# with PHYRE's selection window, issue 14; the default) and "spec" (tier B written from the spec's
# descriptions and selected with our rules, which the study's older numbers come from). A process
# works on the one TASK_SET_ENV names (default DEFAULT_TASK_SET), read once as it starts:
# `phyre-ros --task-set NAME` sets it for itself and every node it launches, so one run never mixes
# two sets.
TASK_SETS = ("spec", "phyre")
DEFAULT_TASK_SET = "phyre"
TASK_SET_ENV = "PHYRE_ROS_TASK_SET"


def task_set_dir(name: str) -> Path:
    """Where task set ``name`` keeps its selection, task file and action cache."""
    if name not in TASK_SETS:
        raise ValueError(f"unknown task set {name!r}; known: {', '.join(TASK_SETS)}")
    return DATA_DIR / "tasksets" / name


TASK_SET = os.environ.get(TASK_SET_ENV) or DEFAULT_TASK_SET
# An unknown name has no data: whatever reads it says so (the CLI refuses the name first).
TASK_SET_DIR = task_set_dir(TASK_SET) if TASK_SET in TASK_SETS else DATA_DIR / "tasksets" / TASK_SET
SHIPPED_CACHE = TASK_SET_DIR / "action_cache_1000.npz"  # the task set's own cache
