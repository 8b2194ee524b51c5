/* What phyre_bench/native.c shares with Python: native.py hands this file to cffi as it is, so
 * it holds only plain declarations (no #include, no macros); native.c includes it after
 * <stdint.h>. */

typedef struct { double x, y; } vec;  /* cpVect */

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
} chipmunk_api;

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

int run_blocks(const chipmunk_api *cp, block_run *r, int *steps_taken);
void paint_frames(uint8_t *images, int size, int16_t *ranks, int step, int offset,
                  int n_polygons, const int *counts, const double *points, int n_circles,
                  const double *circles, const int *shape_frame, const int *shape_rank,
                  const int *shape_color, int update_ranks);
void touching_frames(const uint8_t *frames, long n_frames, int height, int width, int green,
                     int goal_a, int goal_b, int reach, uint8_t *flags);
