/* What phyre_bench/native.c shares with Python: native.py hands this file to cffi as it is, so
 * it holds only plain declarations (no #include, no macros); native.c includes it after
 * <stdint.h>. */

typedef struct { double x, y; } vec;  /* cpVect */
typedef struct { double a, b, c, d, tx, ty; } transform;  /* cpTransform */

/* Chipmunk's functions, from pymunk's library (its cpSpace and cpBody as void pointers). */
typedef struct {
    void (*step)(void *space, double dt);
    unsigned char (*sleeping)(void *body);
    double (*energy)(void *body);
    double (*get_spin)(void *body);
    void (*set_spin)(void *body, double spin);
    vec (*position)(void *body);
    vec (*velocity)(void *body);
    double (*angle)(void *body);
    /* World.__init__'s and _free_space's */
    void *(*body_new)(double mass, double moment);
    void *(*body_new_static)(void);
    void (*set_position)(void *body, vec position);
    void (*set_angle)(void *body, double angle);
    void *(*poly_new)(void *body, int count, vec *vertices, transform t, double radius);
    void *(*circle_new)(void *body, double radius, vec offset);
    void (*set_friction)(void *shape, double friction);
    void (*set_elasticity)(void *shape, double elasticity);
    void (*set_collision_type)(void *shape, uintptr_t type);
    void (*set_density)(void *shape, double density);
    void *(*add_body)(void *space, void *body);
    void *(*add_shape)(void *space, void *shape);
    void (*space_free)(void *space);
    void (*shape_free)(void *shape);
    void (*body_free)(void *body);
} chipmunk_api;

/* How World builds a list of objects (World.__init__ says in which order): object i's body is
 * dynamic or static, at poses[3i..3i+2] (x, y, angle), with the parts part_end[i-1] (0 for i = 0)
 * to part_end[i] - 1 and collision type collision_types[i]. Part p is a polygon of
 * vertex_counts[p] vertices, the next ones of vertices (x, y pairs), or, where vertex_counts[p]
 * is 0, a circle of circles[3p] radius centred at circles[3p + 1], circles[3p + 2]. */
typedef struct {
    int n_objects;
    const int *dynamic;
    const double *poses;
    const uintptr_t *collision_types;
    const int *part_end;
    const int *vertex_counts;
    const double *vertices;
    const double *circles;
} object_recipes;

typedef struct {
    void *space;
    void **dynamic;  /* the dynamic bodies */
    double *idle_energy;  /* per dynamic body: at or below it, angular damping skips the body */
    int n_dynamic;
    int ball_ball;  /* a two-ball goal (judged after every step), else a contact goal */
    void *goal_a, *goal_b;
    double touch_distance;
    int read_ahead;  /* Physics.read_ahead: distances from where the next update puts a body */
    int *pending_events;  /* goal contact events not yet judged (the contact callbacks count) */
    int touching;  /* whether the contact goal touches now, as the last judgement left it */
    int early_stop, max_steps, stride, recording;
    /* Recording writes each recorded state's World.pose of every dynamic body (x, y, angle) to
     * poses[3 * n_dynamic * k ...] and the frames it stands for to pose_copies[k], for at most
     * max_poses states (n_poses: how many), and calls record() only where python_record asks. */
    double *poses;
    int *pose_copies;
    int max_poses, n_poses, python_record;
    double dt, block_damping;
    int damping_every, steps_for_solution;
    /* World._judge_contacts(steps, streak) → the streak; *solved: its offset or -1; *touching */
    int (*judge)(void *ctx, int steps, int streak, int *solved, int *touching);
    int (*record)(void *ctx, int copies);  /* nonzero: Python raised, stop */
    double (*exact_hypot)(double dx, double dy);  /* math.hypot */
    void *ctx;
} block_run;

/* Build the objects into space; their bodies and shapes (in order) go to bodies and shapes. */
void add_objects(const chipmunk_api *cp, void *space, const object_recipes *objects,
                 double skin, double friction, double elasticity, double density,
                 uintptr_t *bodies, uintptr_t *shapes);
/* Free a space, then its shapes, then its bodies (World's _free_space). */
void free_world(const chipmunk_api *cp, void *space, const uintptr_t *shapes, int n_shapes,
                const uintptr_t *bodies, int n_bodies);
int run_blocks(const chipmunk_api *cp, block_run *r, int *steps_taken);
void paint_frames(uint8_t *images, int size, int16_t *ranks, int step, int offset,
                  int n_polygons, const int *counts, const double *points, int n_circles,
                  const double *circles, const int *shape_frame, const int *shape_rank,
                  const int *shape_color, int update_ranks);
void touching_frames(const uint8_t *frames, long n_frames, int height, int width, int green,
                     int goal_a, int goal_b, int reach, uint8_t *flags);
