/* ---- the interface ------------------------------------------------------------------
 * the functions of deca_api.h around the rule of deca_rule.c: checking an observation,
 * the state's set-up and reset, the localiser's estimate, and the names of pairs,
 * transitions, modes and events.
 */

static int finite3(const double v[3], double limit)
{
    int k;
    for (k = 0; k < 3; ++k)
        if (!(fabs(v[k]) <= limit)) return 0;       /* NaN fails too */
    return 1;
}

static int observation_ok(const deca_state *s, const deca_observation *o)
{
    int k;
    if (!finite3(o->q, DECA_Q_LIMIT) || !(fabs(o->q[2]) <= DECA_ANGLE_LIMIT)) return 0;
    if (!finite3(o->wrench, DECA_WRENCH_LIMIT) || !(fabs(o->t) <= 1e9)) return 0;
    if (s->has_t && o->t < s->t_prev) return 0;            /* the clock went back */
    for (k = 0; k < DECA_MARKING_WORDS; ++k)
        if (o->marking.bits[k] & ~DECA_PAIR_MASK[k]) return 0;
    return 1;
}

void deca_reset(deca_state *s)
{
    int k;
    s->seating = s->backing = s->touched = 0;
    s->has_lost_since = s->has_off_since = 0;
    s->last_contact = s->acting = -1;
    for (k = 0; k < 3; ++k) s->last[k] = s->reverse[k] = s->kept[k] = 0.0;
    s->backoff_until = -1.0;
    s->lost_since = s->off_since = 0.0;
    s->route_entry = -2;                               /* nothing cached */
    s->entry_phase = ENTRY_NONE;
    if (DECA_START >= 0 && !DECA_NULL_COVERED) {
        /* the task starts in contact and has no approach: no contact read at the start is
           a contact lost (a resting contact the wrench monitor cannot see) */
        s->touched = 1;
        s->last_contact = DECA_START;
    }
    s->has_t = 0;
    s->has_prev_pose = 0;
    for (k = 0; k < 3; ++k) s->moved[k] = 0.0;
    if (s->localise) loc_reset(s);
}

int deca_init(deca_state *s, const deca_config *cfg)
{
    int k;
    double travel;
    if (!s || !cfg || !(cfg->speed > 0.0 && cfg->speed <= 1e7) || !(cfg->lead >= 0.0)
        || !(cfg->lead < 10.0) || !(cfg->backoff >= 0.0) || !(cfg->backoff < 1e3)
        || !(cfg->regain >= 0.0) || !(cfg->regain < 1e3) || !finite3(cfg->box, 1e6))
        return DECA_BAD_INPUT;
    memset(s, 0, sizeof *s);
    s->speed = cfg->speed;
    s->lead = cfg->lead;
    s->backoff = cfg->backoff;
    s->regain = cfg->regain;
    travel = DECA_REGAIN_AFTER / py_max(s->speed, 1e-9);
    s->regain_delay = py_max(DECA_REGAIN_FLOOR, py_min(s->regain, travel));
    s->regain_gap = travel < DECA_REGAIN_FLOOR ? DECA_REGAIN_GAP : HUGE_VAL;
    s->localise = 0;
    for (k = 0; k < 3; ++k) {
        s->box[k] = cfg->box[k];
        if (cfg->box[k] > 0.0) s->localise = 1;
        if (cfg->box[k] < 0.0) return DECA_BAD_INPUT;
    }
    s->depth = sqrt(pow(s->box[0], 2.0) + pow(s->box[1], 2.0)) + 1.0;
    s->drift[0] = s->box[0] == 0.0 ? 0.0 : pow(DECA_DRIFT, 2.0);
    s->drift[1] = s->box[1] == 0.0 ? 0.0 : pow(DECA_DRIFT, 2.0);
    s->drift[2] = s->box[2] == 0.0 ? 0.0 : pow(DECA_DRIFT / DECA_LEVER, 2.0);
    deca_reset(s);
    return DECA_OK;
}

unsigned long deca_state_size(void)
{
    return (unsigned long)sizeof(deca_state);
}

int deca_decide(deca_state *s, const deca_observation *o, deca_command *c)
{
    double q[3], w[3], qdot[3], moved[3];
    int status, k;
    if (!s || !o || !c) return DECA_BAD_INPUT;
    if (!observation_ok(s, o)) {
        s->events[DECA_EV_BAD_INPUT]++;
        c->qdot[0] = c->qdot[1] = c->qdot[2] = 0.0;
        c->transition = -1;
        c->mode = DECA_MODE_HOLD;
        return DECA_BAD_INPUT;
    }
    note_pose(s, o->q, o->t, moved);
    if (!s->localise) {
        for (k = 0; k < 3; ++k) s->moved[k] = moved[k];
        return decide_core(s, &o->marking, o->q, o->t, o->wrench, c);
    }
    loc_update(s, &o->marking, o->q, o->t);
    loc_correct(s, o->q, q);
    loc_rotate(s, -1, o->wrench, w);
    loc_rotate(s, -1, moved, s->moved);
    status = decide_core(s, &o->marking, q, o->t, w, c);
    loc_rotate(s, 1, c->qdot, qdot);
    c->qdot[0] = qdot[0];
    c->qdot[1] = qdot[1];
    c->qdot[2] = qdot[2];
    return status;
}

void deca_estimate(const deca_state *s, double e[3], double sigma[3])
{
    int k;
    for (k = 0; k < 3; ++k) {
        e[k] = s->e[k];
        sigma[k] = sqrt(py_max(s->P[k][k], 0.0));
    }
}

void deca_correct(const deca_state *s, const double q_bel[3], double q[3])
{
    frame_invert(s->e, q_bel, q);
}

void deca_covariance(const deca_state *s, const double q[3], double cov[9])
{
    double D[3][3], DP[3][3], c = cos(s->e[2]), sn = sin(s->e[2]);
    int i, j;
    D[0][0] = -c;  D[0][1] = -sn; D[0][2] = q[1];
    D[1][0] = sn;  D[1][1] = -c;  D[1][2] = -q[0];
    D[2][0] = 0.0; D[2][1] = 0.0; D[2][2] = -1.0;
    for (i = 0; i < 3; ++i) mat_vec((const double (*)[3])s->P, D[i], DP[i]);
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            cov[3 * i + j] = 0.0 + DP[i][0] * D[j][0] + DP[i][1] * D[j][1] + DP[i][2] * D[j][2];
}

const char *deca_pair_name(int pair)
{
    return pair >= 0 && pair < DECA_N_PAIRS ? DECA_PAIR_NAMES[pair] : 0;
}

int deca_pair_index(const char *name)
{
    int i;
    if (!name) return -1;
    for (i = 0; i < DECA_N_PAIRS; ++i)
        if (strcmp(DECA_PAIR_NAMES[i], name) == 0) return i;
    return -1;
}

const char *deca_transition_name(int transition)
{
    return transition >= 0 && transition < DECA_N_TRANSITIONS ? DECA_TRANSITION_NAMES[transition]
                                                               : 0;
}

const char *deca_mode_name(int mode)
{
    static const char *const names[DECA_N_MODES] = {
        "interp", "nearest", "seat", "goal", "backoff", "hold", "regain", "subset",
        "in_progress", "regain_move", "entry"};
    return mode >= 0 && mode < DECA_N_MODES ? names[mode] : 0;
}

const char *deca_event_name(int event)
{
    static const char *const names[DECA_N_EVENTS] = {
        "in_progress", "subset_state", "lost_contact", "regain_move", "unknown_state",
        "no_command", "outside_grid", "nearest_node", "slowed", "seat", "goal",
        "localise_update", "localise_reject", "localise_search", "localise_inflate",
        "localise_slid_off", "not_stored", "outside_band", "bad_input", "in_region", "entry",
        "closing_corner", "goal_turn", "regain_brake", "loss_ahead", "approach_brake"};
    return event >= 0 && event < DECA_N_EVENTS ? names[event] : 0;
}

unsigned long deca_event(const deca_state *s, int event)
{
    return s && event >= 0 && event < DECA_N_EVENTS ? (unsigned long)s->events[event] : 0ul;
}

int deca_expected(const deca_marking *m, deca_marking *target)
{
    int k;
    if (!m || !target) return 0;
    for (k = 0; k < DECA_N_ENTRIES; ++k)
        if (marking_equal(&DECA_ENTRIES[k].marking, m)) {
            *target = DECA_ENTRIES[k].target;
            return 1;
        }
    return 0;
}
