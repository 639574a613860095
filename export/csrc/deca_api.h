/* The decision rule's interface (the task's sizes are defined above this point).
 *
 * One call per control cycle:
 *     deca_observation o = {marking, {x, y, alpha}, t, {fx, fy, m}};
 *     int status = deca_decide(&state, &o, &command);
 * The state is the caller's (no globals change, nothing is allocated); deca_init fills it
 * for one insertion, deca_reset starts the next one. Units: mm, rad, s, N, N mm.
 */
#include <stdint.h>

#ifdef __cplusplus
extern "C" {                /* callable from a C++ controller */
#endif

#define DECA_OK 0           /* a command from the tables (or a rule of the executor)     */
#define DECA_CLAMPED 1      /* q outside the state's table grid (or its stored band, in a
                               sparse export): the edge's value was used                 */
#define DECA_NO_COMMAND 2   /* no command at q (no feasible node, unknown state, a cell a
                               sparse export did not store): backs off, then holds       */
#define DECA_BAD_INPUT 3    /* NaN / infinite / absurd input, or an unknown pair bit: the
                               command is zero and the state is untouched                */

typedef struct {            /* a contact state: bit i set when pair i is in contact       */
    uint32_t bits[DECA_MARKING_WORDS];
} deca_marking;

typedef struct {
    deca_marking marking;   /* the contact state the caller's monitor recognises          */
    double q[3];            /* the part's configuration (mm, mm, rad), the robot's frame  */
    double t;               /* s, the controller's clock (non-decreasing)                 */
    double wrench[3];       /* wrist wrench on the part (N, N, N mm), the robot's frame   */
} deca_observation;

typedef struct {
    double qdot[3];         /* velocity command (mm/s, mm/s, rad/s), the robot's frame    */
    int transition;         /* the net transition commanded (deca_transition_name), -1   */
    int mode;               /* DECA_MODE_* (deca_mode_name)                               */
} deca_command;

typedef struct {
    double speed;           /* mm/s: ||(x', y', l alpha')|| of the command                */
    double lead;            /* s: the loop's delay (decision + interface + servo / 2)     */
    double backoff;         /* s of reversing after an unknown state (0.02)               */
    double regain;          /* s of keeping the last command after losing contact (0.05)  */
    double box[3];          /* calibration half-widths (mm, mm, rad); all 0: no estimator */
} deca_config;

enum {
    DECA_MODE_INTERP, DECA_MODE_NEAREST, DECA_MODE_SEAT, DECA_MODE_GOAL, DECA_MODE_BACKOFF,
    DECA_MODE_HOLD, DECA_MODE_REGAIN, DECA_MODE_SUBSET, DECA_MODE_IN_PROGRESS,
    DECA_MODE_REGAIN_MOVE, DECA_MODE_ENTRY, DECA_N_MODES
};

enum {  /* counted in deca_state.events, as the Python executor counts its events */
    DECA_EV_IN_PROGRESS, DECA_EV_SUBSET_STATE, DECA_EV_LOST_CONTACT, DECA_EV_REGAIN_MOVE,
    DECA_EV_UNKNOWN_STATE, DECA_EV_NO_COMMAND, DECA_EV_OUTSIDE_GRID, DECA_EV_NEAREST_NODE,
    DECA_EV_SLOWED, DECA_EV_SEAT, DECA_EV_GOAL, DECA_EV_LOCALISE_UPDATE,
    DECA_EV_LOCALISE_REJECT, DECA_EV_LOCALISE_SEARCH, DECA_EV_LOCALISE_INFLATE,
    DECA_EV_LOCALISE_SLID_OFF, DECA_EV_NOT_STORED, DECA_EV_OUTSIDE_BAND, DECA_EV_BAD_INPUT,
    DECA_EV_IN_REGION, DECA_EV_ENTRY, DECA_EV_CLOSING_CORNER, DECA_EV_GOAL_TURN,
    DECA_EV_REGAIN_BRAKE, DECA_EV_LOSS_AHEAD, DECA_EV_APPROACH_BRAKE, DECA_N_EVENTS
};

typedef struct {            /* the calibration estimate's memory of one contact pair      */
    double last_q[3];       /* q_bel where it was last measured                           */
    double since;           /* s when it entered the marking                              */
    double skip[5];         /* (x, y, alpha, room, radius) when last evaluated            */
    int32_t rejects;        /* gated measurements in a row                                */
    uint8_t has_last, has_since, has_skip;
} deca_pair_memory;

typedef struct {
    /* configuration (deca_init) */
    double speed, lead, backoff, regain, regain_delay, regain_gap;
    int localise;
    double box[3], depth, drift[3];
    /* the executor */
    int seating, backing, touched, has_lost_since, has_off_since;
    int last_contact, acting;            /* policy entries, -1: none                      */
    double last[3], reverse[3], kept[3];
    double q_now[3];        /* the configuration of the decision under way (the region)   */
    double prev_pose[4];    /* x, y, alpha, t of the last observation (robot's frame) ...   */
    int has_prev_pose;
    double moved[3];        /* ... and the part's velocity from the last two (fixture's)    */
    double backoff_until, lost_since, off_since;
    deca_marking route_marking;          /* cache: the last marking looked up ...         */
    int route_entry;                     /* ... and its policy entry (-1: none)           */
    int entry_phase;                     /* the aligned entry's move (deca_entry.c)       */
    double entry_target[3], entry_align[3];
    /* the calibration estimate (an extended Kalman filter on the fixture's offset) */
    double e[3], P[3][3], t_prev;
    double trig_angle, trig[4];          /* cos, sin of e[2] and of -e[2], for e[2] = ... */
    int has_t, has_prev, has_clear, has_trig;
    deca_marking prev_marking, clear_marking;
    double prev_q[3], clear[5];          /* the last all-clear pass: x, y, alpha, slack, R */
    deca_pair_memory pair[DECA_N_PAIRS];
    uint32_t events[DECA_N_EVENTS];
} deca_state;

int deca_init(deca_state *s, const deca_config *cfg);   /* DECA_OK or DECA_BAD_INPUT */
unsigned long deca_state_size(void);                     /* sizeof(deca_state), for an FFI */
void deca_reset(deca_state *s);                          /* a new insertion (events stay) */
int deca_decide(deca_state *s, const deca_observation *o, deca_command *c);

/* The estimate: e (mm, mm, rad) and its one-sigma spread; q_bel in the fixture's frame as
 * estimated, and that q's 3x3 covariance (row-major) -- what a pose-using monitor reads. */
void deca_estimate(const deca_state *s, double e[3], double sigma[3]);
void deca_correct(const deca_state *s, const double q_bel[3], double q[3]);
void deca_covariance(const deca_state *s, const double q[3], double cov[9]);

const char *deca_pair_name(int pair);           /* "b-5"; NULL outside 0..N_PAIRS-1    */
int deca_pair_index(const char *name);          /* -1: no such pair                     */
const char *deca_transition_name(int transition);
const char *deca_mode_name(int mode);
const char *deca_event_name(int event);
unsigned long deca_event(const deca_state *s, int event);   /* its count so far */
int deca_expected(const deca_marking *m, deca_marking *target);   /* 1: on the plan   */

#ifdef __cplusplus
}
#endif
