"""The hot loops, compiled (``native.c``): ``World``'s building of its objects and its step loop
(``run_blocks``), ``render``'s painter and the ``touch`` classifier's test. Built with the
machine's C compiler on first use into ``build/native/`` (one file per version of the source, so
an edit rebuilds it; written under a temporary name and renamed, so processes starting together
do not trip over each other), and loaded with cffi; the C code calls pymunk's Chipmunk.

``lib`` is None, with ``UNAVAILABLE`` saying why, where no compiler could build it: ``World`` then
builds its objects with one cffi call per Chipmunk call, ``run_world`` steps with its step-by-step
loop, ``render`` paints with numpy and ``touch`` looks with numpy, to the same results, slower."""
from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import cffi

SOURCE = Path(__file__).with_name("native.c")
BUILD_DIR = Path(__file__).resolve().parent.parent / "build" / "native"
# -ffp-contract=off: a fused multiply-add would round differently from Python's arithmetic.
CFLAGS = ["-O2", "-shared", "-fPIC", "-ffp-contract=off"]

HEADER = SOURCE.with_name("native.h")  # the declarations C and cffi share
# chipmunk_api's fields: the Chipmunk functions of pymunk's library they point to
API_FUNCTIONS = {"step": "cpSpaceStep", "sleeping": "cpBodyIsSleeping",
                 "energy": "cpBodyKineticEnergy", "get_spin": "cpBodyGetAngularVelocity",
                 "set_spin": "cpBodySetAngularVelocity", "position": "cpBodyGetPosition",
                 "velocity": "cpBodyGetVelocity", "angle": "cpBodyGetAngle",
                 "body_new": "cpBodyNew", "body_new_static": "cpBodyNewStatic",
                 "set_position": "cpBodySetPosition", "set_angle": "cpBodySetAngle",
                 "poly_new": "cpPolyShapeNew", "circle_new": "cpCircleShapeNew",
                 "set_friction": "cpShapeSetFriction", "set_elasticity": "cpShapeSetElasticity",
                 "set_collision_type": "cpShapeSetCollisionType",
                 "set_density": "cpShapeSetDensity", "add_body": "cpSpaceAddBody",
                 "add_shape": "cpSpaceAddShape", "space_free": "cpSpaceFree",
                 "shape_free": "cpShapeFree", "body_free": "cpBodyFree"}


def _build() -> Path:
    """The compiled loop of this source, built now if no process built it before."""
    digest = hashlib.sha256(SOURCE.read_bytes() + HEADER.read_bytes()
                            + " ".join(CFLAGS).encode()).hexdigest()[:16]
    library = BUILD_DIR / f"native_{digest}.so"
    if library.exists():
        return library
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise OSError("no C compiler (cc or gcc) to build phyre_bench/native.c")
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=BUILD_DIR, suffix=".so", delete=False) as tmp:
        partial = Path(tmp.name)
    try:
        done = subprocess.run([compiler, *CFLAGS, "-o", str(partial), str(SOURCE), "-lm"],
                              capture_output=True, text=True)
        if done.returncode:
            raise OSError(f"{compiler} could not build {SOURCE.name}: {done.stderr.strip()}")
        os.replace(partial, library)
    finally:
        partial.unlink(missing_ok=True)
    return library


def _load():
    ffi = cffi.FFI()
    # cffi parses the comments away, but not preprocessor lines, which the header has none of.
    ffi.cdef(HEADER.read_text())
    return ffi, ffi.dlopen(str(_build()))


def chipmunk_api(address_of):
    """The chipmunk_api struct, ``address_of(name)`` giving each function's address in pymunk's
    library (world.py has pymunk; this module does not import it, so the painter does not)."""
    api = ffi.new("chipmunk_api *")
    fields = dict(ffi.typeof("chipmunk_api").fields)
    for field_name, function in API_FUNCTIONS.items():
        setattr(api, field_name, ffi.cast(fields[field_name].type, address_of(function)))
    return api


class Run:
    """What the callbacks of one run need (its ``ctx``): ``judge(steps, streak)`` → (streak, the
    solving step's offset or -1, whether the goal touches now), ``record(copies)``, and an
    exception either raised, for the caller to raise again once the C loop has returned (cffi
    callbacks cannot raise through C)."""

    def __init__(self, judge, record):
        self.judge, self.record, self.error = judge, record, None


def _judge(ctx, steps, streak, solved, touching):
    run = ffi.from_handle(ctx)
    try:
        streak, solved[0], touching[0] = run.judge(steps, streak)
        return streak
    except BaseException as err:  # noqa: BLE001 - raised again by World.run_blocks
        run.error, solved[0] = err, -2
        return 0


def _record(ctx, copies):
    run = ffi.from_handle(ctx)
    try:
        run.record(copies)
        return 0
    except BaseException as err:  # noqa: BLE001 - raised again by World.run_blocks
        run.error = err
        return 1


try:
    ffi, lib = _load()
    UNAVAILABLE = ""
    JUDGE = ffi.callback("int(void *, int, int, int *, int *)", _judge)
    RECORD = ffi.callback("int(void *, int)", _record)
    EXACT_HYPOT = ffi.callback("double(double, double)", math.hypot)
except OSError as err:
    ffi = lib = None
    UNAVAILABLE = str(err)


if __name__ == "__main__":  # `make setup`: build it now, and say so when it cannot be built
    print(f"compiled step loop, painter and touch test: {UNAVAILABLE or 'built'}"
          + (" (they run in Python and numpy, slower)" if UNAVAILABLE else ""))
