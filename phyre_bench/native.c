/* The hot loops in C (phyre_bench/native.py builds and loads them): World's building of its
 * objects, World.run_blocks' step loop, render.py's painter and the touch classifier's test.
 *
 * The step loop (world.py documents the rule). Python's work between Chipmunk steps cost a third
 * of a status-only simulation; here the
 * same Chipmunk calls happen in the same order with the same double arithmetic, so every run is
 * bit for bit the Python loop's. Recorded states are the moving bodies' poses, which C writes into
 * an array for the painter. Python is called back only for what stays there: the goal's
 * contact events (rare, replayed by World._judge_contacts), a state's object features, and a
 * two-ball distance within rounding of the threshold (Python's math.hypot decides, as before).
 *
 * Built with -ffp-contract=off: a fused multiply-add would round differently from Python. */
#define _GNU_SOURCE  /* memrchr */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "native.h"

enum { NOT_SOLVED_RUN = 0, SOLVED_RUN = 1, FAILED_RUN = -1 };

/* World.__init__'s loop over its objects, the same Chipmunk calls in the same order: a body, its
 * position and angle, its shapes and their materials, then the body and its shapes into the space.
 * From Python these were some 80 cffi calls a world, as long as its simulation's first frame. */
void add_objects(const chipmunk_api *cp, void *space, const object_recipes *objects,
                 double skin, double friction, double elasticity, double density,
                 uintptr_t *bodies, uintptr_t *shapes) {
    const transform identity = {1.0, 0.0, 0.0, 1.0, 0.0, 0.0};
    const double *vertices = objects->vertices;
    int part = 0;
    for (int i = 0; i < objects->n_objects; i++) {
        int dynamic = objects->dynamic[i], first = part;
        void *body = dynamic ? cp->body_new(0.0, 0.0) : cp->body_new_static();
        vec at = {objects->poses[3 * i], objects->poses[3 * i + 1]};
        cp->set_position(body, at);
        cp->set_angle(body, objects->poses[3 * i + 2]);
        for (; part < objects->part_end[i]; part++) {
            int count = objects->vertex_counts[part];
            void *shape;
            if (count) {
                shape = cp->poly_new(body, count, (vec *)vertices, identity, skin);
                vertices += 2 * count;
            } else {
                vec centre = {objects->circles[3 * part + 1], objects->circles[3 * part + 2]};
                shape = cp->circle_new(body, objects->circles[3 * part], centre);
            }
            cp->set_friction(shape, friction);
            cp->set_elasticity(shape, elasticity);
            cp->set_collision_type(shape, objects->collision_types[i]);
            if (dynamic)
                cp->set_density(shape, density);
            shapes[part] = (uintptr_t)shape;
        }
        cp->add_body(space, body);
        for (int p = first; p < part; p++)
            cp->add_shape(space, (void *)shapes[p]);
        bodies[i] = (uintptr_t)body;
    }
}

void free_world(const chipmunk_api *cp, void *space, const uintptr_t *shapes, int n_shapes,
                const uintptr_t *bodies, int n_bodies) {
    cp->space_free(space);
    for (int i = 0; i < n_shapes; i++)
        cp->shape_free((void *)shapes[i]);
    for (int i = 0; i < n_bodies; i++)
        cp->body_free((void *)bodies[i]);
}

/* World.pose's (x, y) of a body. */
static vec where(const chipmunk_api *cp, const block_run *r, void *body) {
    vec p = cp->position(body);
    if (r->read_ahead && !cp->sleeping(body)) {
        vec v = cp->velocity(body);
        p.x = p.x + v.x * r->dt;
        p.y = p.y + v.y * r->dt;
    }
    return p;
}

static int balls_touch(const chipmunk_api *cp, const block_run *r) {
    vec a = where(cp, r, r->goal_a), b = where(cp, r, r->goal_b);
    double dx = a.x - b.x, dy = a.y - b.y, distance = hypot(dx, dy);
    /* libm's hypot and Python's may differ in the last bit: near the threshold, ask Python */
    if (fabs(distance - r->touch_distance) <= 1e-12 * r->touch_distance)
        distance = r->exact_hypot(dx, dy);
    return distance < r->touch_distance;
}

/* World._step_two_balls: ``steps`` steps, the goal measured after each → the offset of the step
 * whose streak reached steps_for_solution, or -1. */
static int step_two_balls(const chipmunk_api *cp, const block_run *r, int steps, int *streak) {
    for (int offset = 0; offset < steps; offset++) {
        cp->step(r->space, r->dt);
        if (balls_touch(cp, r)) {
            if (++*streak >= r->steps_for_solution)
                return offset;
        } else {
            *streak = 0;
        }
    }
    return -1;
}

/* World._judge_contacts over the ``steps`` steps just taken; -2 when Python raised. */
static int judge_contacts(block_run *r, int steps, int *streak) {
    if (*r->pending_events) {
        int solved = -1;
        *r->pending_events = 0;
        *streak = r->judge(r->ctx, steps, *streak, &solved, &r->touching);
        return solved;
    }
    if (!r->touching) {
        *streak = 0;
        return -1;
    }
    *streak += steps;
    return *streak >= r->steps_for_solution ? r->steps_for_solution - (*streak - steps) - 1 : -1;
}

/* Record the present state, standing for ``copies`` frames (see block_run); nonzero: stop (no
 * room left, or Python raised). */
static int record_state(const chipmunk_api *cp, block_run *r, int copies) {
    if (r->n_poses >= r->max_poses)
        return 1;
    double *pose = r->poses + 3 * r->n_dynamic * r->n_poses;
    for (int i = 0; i < r->n_dynamic; i++, pose += 3) {
        void *body = r->dynamic[i];
        vec p = where(cp, r, body);
        double angle = cp->angle(body);
        if (r->read_ahead && !cp->sleeping(body))
            angle = angle + cp->get_spin(body) * r->dt;
        pose[0] = p.x;
        pose[1] = p.y;
        pose[2] = angle;
    }
    r->pose_copies[r->n_poses++] = copies;
    return r->python_record ? r->record(r->ctx, copies) : 0;
}

static int all_asleep(const chipmunk_api *cp, const block_run *r) {
    for (int i = 0; i < r->n_dynamic; i++)
        if (!cp->sleeping(r->dynamic[i]))
            return 0;
    return 1;
}

int run_blocks(const chipmunk_api *cp, block_run *r, int *steps_taken) {
    const int every = r->damping_every, needed = r->steps_for_solution;
    int streak = 0, solved;
    for (int start = 0; start < r->max_steps; start += every) {
        int count = r->max_steps - start < every ? r->max_steps - start : every;
        int recorded = r->recording && start % r->stride == 0;
        if (r->ball_ball) {
            solved = step_two_balls(cp, r, 1, &streak);
            if (solved >= 0) {
                if (recorded && record_state(cp, r, 1))
                    return FAILED_RUN;
                *steps_taken = start + 1;
                return SOLVED_RUN;
            }
        } else {
            cp->step(r->space, r->dt);
        }
        if (r->early_stop && all_asleep(cp, r)) {
            if (!r->ball_ball) {
                solved = judge_contacts(r, 1, &streak);
                if (solved == -2)
                    return FAILED_RUN;
                if (solved >= 0) {
                    if (recorded && record_state(cp, r, 1))
                        return FAILED_RUN;
                    *steps_taken = start + 1;
                    return SOLVED_RUN;
                }
            }
            /* Nothing moves any more: the goal keeps its current truth value to the end. */
            int solvable = streak && streak + r->max_steps - 1 - start >= needed;
            if (r->recording) {
                int last = solvable ? start + needed - streak : r->max_steps - 1;
                int copies = last / r->stride - start / r->stride + recorded;
                if (copies && record_state(cp, r, copies))
                    return FAILED_RUN;
            }
            *steps_taken = start + 1;
            return solvable ? SOLVED_RUN : NOT_SOLVED_RUN;
        }
        if (recorded && record_state(cp, r, 1))
            return FAILED_RUN;
        if (r->ball_ball) {
            solved = step_two_balls(cp, r, count - 1, &streak);
            if (solved >= 0)
                solved += 1;  /* an offset after the block's first step */
        } else {
            for (int k = 1; k < count; k++)
                cp->step(r->space, r->dt);
            solved = judge_contacts(r, count, &streak);
            if (solved == -2)
                return FAILED_RUN;
        }
        if (solved >= 0) {
            *steps_taken = start + 1 + solved;
            return SOLVED_RUN;
        }
        if (count == every) {
            for (int i = 0; i < r->n_dynamic; i++) {
                void *body = r->dynamic[i];
                if (!cp->sleeping(body) && cp->energy(body) > r->idle_energy[i])
                    cp->set_spin(body, cp->get_spin(body) * r->block_damping);
            }
        }
    }
    *steps_taken = r->max_steps;
    return NOT_SOLVED_RUN;
}


/* render.py's painter (_paint_frames): F frames over one static layer, each shape scan-converted
 * on the sampled rows and columns of a 256-px scene (every step-th, from offset), the highest
 * rank covering a pixel showing, unless the layer holds a higher rank there. The arithmetic is
 * numpy's, operation for operation, so every frame is bit for bit the numpy painter's.
 *
 * polygons: count vertices each, their x, y in ``points`` (all polygons one after the other);
 * circles: x, y, radius each. ``shape_frame``, ``shape_rank`` and ``shape_color`` run over the
 * polygons, then the circles. ``update_ranks`` (one frame only): record what is painted in
 * ``ranks``. */
#define SCENE 256

static void paint_span(uint8_t *image, int16_t *ranks, int size, int step, int offset, int frame,
                       int rank, int color, int row, double start, double stop, int update_ranks) {
    if (row < 0 || row >= SCENE || !(stop > start))
        return;
    double first_column = ceil((start - offset) / step), end_column = ceil((stop - offset) / step);
    long first = first_column < 0 ? 0 : first_column > size ? size : (long)first_column;
    long end = end_column < 0 ? 0 : end_column > size ? size : (long)end_column;
    long area = (long)size * size, line = (long)((row - offset) / step) * size;
    uint8_t *pixels = image + frame * area + line;
    int16_t *below = ranks + line;
    for (long j = first; j < end; j++) {
        if (below[j] < rank) {
            pixels[j] = (uint8_t)color;
            if (update_ranks)
                below[j] = (int16_t)rank;
        }
    }
}

/* The first sampled row at or above ``row``: row + (offset - row) mod step, Python's modulo. */
static long first_sampled(long row, int step, int offset) {
    long gap = (offset - row) % step;
    return row + (gap < 0 ? gap + step : gap);
}

static void paint_polygon(uint8_t *image, int16_t *ranks, int size, int step, int offset,
                          int frame, int rank, int color, const double *xy, int count,
                          int update_ranks) {
    double low = xy[1], high = xy[1];
    for (int k = 1; k < count; k++) {
        low = xy[2 * k + 1] < low ? xy[2 * k + 1] : low;
        high = xy[2 * k + 1] > high ? xy[2 * k + 1] : high;
    }
    double top = ceil(low - 0.5), bottom = floor(high - 0.5);
    long y0 = (long)(top > 0 ? top : 0), y1 = (long)(bottom < SCENE - 1 ? bottom : SCENE - 1);
    for (long row = first_sampled(y0, step, offset); row <= y1; row += step) {
        double yc = row + 0.5, left = INFINITY, right = -INFINITY;
        for (int k = 0; k < count; k++) {
            const double *a = xy + 2 * k, *b = xy + 2 * ((k + 1) % count);
            double lo = a[1] < b[1] ? a[1] : b[1], hi = a[1] > b[1] ? a[1] : b[1], dy = b[1] - a[1];
            if (yc >= lo && yc <= hi && dy != 0) {
                double t = (yc - a[1]) / dy, x = a[0] + t * (b[0] - a[0]);
                left = x < left ? x : left;
                right = x > right ? x : right;
            }
        }
        if (isfinite(left) && isfinite(right))
            paint_span(image, ranks, size, step, offset, frame, rank, color, (int)row, rint(left),
                       rint(right), update_ranks);
    }
}

static void paint_circle(uint8_t *image, int16_t *ranks, int size, int step, int offset,
                         int frame, int rank, int color, const double *circle, int update_ranks) {
    double cx = circle[0] - 0.5, cy = circle[1] - 0.5, radius = circle[2];
    long y0 = (long)ceil(cy - radius), y1 = (long)floor(cy + radius);
    for (long row = first_sampled(y0, step, offset); row <= y1; row += step) {
        double dy = row - cy, square = radius * radius - dy * dy;
        double half = sqrt(square > 0.0 ? square : 0.0);
        paint_span(image, ranks, size, step, offset, frame, rank, color, (int)row,
                   ceil(cx - half), floor(cx + half) + 1, update_ranks);
    }
}

void paint_frames(uint8_t *images, int size, int16_t *ranks, int step, int offset,
                  int n_polygons, const int *counts, const double *points, int n_circles,
                  const double *circles, const int *shape_frame, const int *shape_rank,
                  const int *shape_color, int update_ranks) {
    int n_shapes = n_polygons + n_circles, lowest = 0x7fff, highest = -1;
    for (int i = 0; i < n_shapes; i++) {
        lowest = shape_rank[i] < lowest ? shape_rank[i] : lowest;
        highest = shape_rank[i] > highest ? shape_rank[i] : highest;
    }
    /* Ranks in increasing order, each painted where the layer holds no higher rank: the highest
     * rank covering a pixel wins (ranks are few: one per object). */
    for (int rank = lowest; rank <= highest; rank++) {
        const double *xy = points;
        for (int i = 0; i < n_polygons; i++) {
            if (shape_rank[i] == rank)
                paint_polygon(images, ranks, size, step, offset, shape_frame[i], rank,
                              shape_color[i], xy, counts[i], update_ranks);
            xy += 2 * counts[i];
        }
        for (int i = 0; i < n_circles; i++) {
            int at = n_polygons + i;
            if (shape_rank[at] == rank)
                paint_circle(images, ranks, size, step, offset, shape_frame[at], rank,
                             shape_color[at], circles + 3 * i, update_ranks);
        }
    }
}

/* phyre_models/touch.py's test, frame by frame: does a goal pixel (``goal_a`` or ``goal_b``) lie
 * within Manhattan distance ``reach`` of a green one (what ``reach`` 4-neighbour dilations of the
 * green pixels cover)? Only the rows between the frame's first and last green pixel are looked
 * at, as in touch.py. ``flags``: one byte per frame. */
void touching_frames(const uint8_t *frames, long n_frames, int height, int width, int green,
                     int goal_a, int goal_b, int reach, uint8_t *flags) {
    long area = (long)height * width;
    for (long n = 0; n < n_frames; n++) {
        const uint8_t *frame = frames + n * area;
        const uint8_t *first = memchr(frame, green, area);
        flags[n] = 0;
        if (!first)
            continue;
        const uint8_t *last = memrchr(frame, green, area);
        int top = (int)((first - frame) / width), bottom = (int)((last - frame) / width);
        for (int y = top; y <= bottom && !flags[n]; y++) {
            const uint8_t *row = frame + (long)y * width;
            for (int x = 0; x < width && !flags[n]; x++) {
                if (row[x] != green)
                    continue;
                for (int dy = -reach; dy <= reach && !flags[n]; dy++) {
                    int yy = y + dy, span = reach - (dy < 0 ? -dy : dy);
                    if (yy < 0 || yy >= height)
                        continue;
                    const uint8_t *near = frame + (long)yy * width;
                    for (int xx = x - span; xx <= x + span; xx++) {
                        if (xx >= 0 && xx < width && (near[xx] == goal_a || near[xx] == goal_b)) {
                            flags[n] = 1;
                            break;
                        }
                    }
                }
            }
        }
    }
}
