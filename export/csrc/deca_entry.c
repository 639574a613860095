/* ---- the aligned entry ------------------------------------------------------------------
 * runtime/entry.py (AlignedEntry._entry_move): from no contact, where the policy takes the
 * entry, retreat along the insertion axis by the turn's sweep, align over the opening,
 * insert straight to the goal, each at the commanded speed, proportionally slower near its
 * end (the align within DECA_SEAT_TIME, the others within seat_time(lead)), and at the
 * approach-speed cap at q and at the lead point.
 * Reached only where the plan has an entry (DECA_HAS_ENTRY); the constants are 0 elsewhere.
 */
enum { ENTRY_NONE, ENTRY_RETREAT, ENTRY_ALIGN, ENTRY_INSERT };

static void entry_begin(deca_state *s, const double q[3])
{
    int axis = DECA_ENTRY_AXIS, k;
    double target[3], across, turn;
    target[0] = target[1] = 0.0;
    target[2] = DECA_ENTRY_ANGLE;
    target[1 - axis] = DECA_ENTRY_CROSS;
    target[axis] = q[axis];
    across = DECA_ENTRY_CROSS - q[1 - axis];
    turn = DECA_LEVER * (DECA_ENTRY_ANGLE - q[2]);
    if (sqrt(across * across + turn * turn) <= DECA_ENTRY_TOL) {
        /* aligned already (a bounce off the goal's contacts): go on inserting */
        for (k = 0; k < 3; ++k) s->entry_target[k] = DECA_GOAL_POSE[k];
        s->entry_phase = ENTRY_INSERT;
    } else if (s->touched) {
        double away = DECA_GOAL_POSE[axis] >= q[axis] ? -1.0 : 1.0;
        target[axis] = q[axis] + away * (DECA_LEVER * fabs(DECA_ENTRY_ANGLE - q[2])
                                         + DECA_RETREAT_MARGIN);
        for (k = 0; k < 3; ++k) s->entry_target[k] = q[k];
        s->entry_target[axis] = target[axis];
        s->entry_phase = ENTRY_RETREAT;
    } else {
        for (k = 0; k < 3; ++k) s->entry_target[k] = target[k];
        s->entry_phase = ENTRY_ALIGN;
    }
    for (k = 0; k < 3; ++k) s->entry_align[k] = target[k];
}

static double entry_distance(const deca_state *s, const double q[3])
{
    double dx = s->entry_target[0] - q[0], dy = s->entry_target[1] - q[1];
    double da = DECA_LEVER * (s->entry_target[2] - q[2]);
    return sqrt(dx * dx + dy * dy + da * da);
}

static int entry_move(deca_state *s, const double q[3], deca_command *c)
{
    double dist, u[3], unit[3], p[3], speed, cap, slow;
    int k;
    if (s->entry_phase == ENTRY_NONE) entry_begin(s, q);
    dist = entry_distance(s, q);
    if (s->entry_phase == ENTRY_RETREAT && dist <= DECA_ALIGN_TOL) {
        s->entry_phase = ENTRY_ALIGN;
        for (k = 0; k < 3; ++k) s->entry_target[k] = s->entry_align[k];
        dist = entry_distance(s, q);
    }
    if (s->entry_phase == ENTRY_ALIGN && dist <= DECA_ENTRY_TOL) {
        s->entry_phase = ENTRY_INSERT;
        for (k = 0; k < 3; ++k) s->entry_target[k] = DECA_GOAL_POSE[k];
        dist = entry_distance(s, q);
    }
    s->events[DECA_EV_ENTRY]++;
    if (dist == 0.0) {
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_ENTRY);
        c->transition = DECA_ENTRY_TRANSITION;
        return DECA_OK;
    }
    u[0] = (s->entry_target[0] - q[0]) / dist;
    u[1] = (s->entry_target[1] - q[1]) / dist;
    u[2] = DECA_LEVER * (s->entry_target[2] - q[2]) / dist;
    /* only the align move needs the slow, overshoot-free approach (runtime/entry.py) */
    slow = s->entry_phase == ENTRY_ALIGN ? DECA_SEAT_TIME
                                         : py_max(DECA_SEAT_LAGS * s->lead, DECA_SEAT_MIN_TIME);
    speed = py_min(s->speed, dist / slow);
    unit[0] = u[0];
    unit[1] = u[1];
    unit[2] = u[2] / DECA_LEVER;
    lead_point(s, q, p);
    cap = py_min(cap_free(q, unit, s->speed), cap_free(p, unit, s->speed));
    cap = spread_cap(s, cap, q, unit);
    if (cap < speed) {
        speed = cap;
        s->events[DECA_EV_SLOWED]++;
    }
    put(s, c, u[0] * speed, u[1] * speed, u[2] / DECA_LEVER * speed, DECA_MODE_ENTRY);
    c->transition = DECA_ENTRY_TRANSITION;
    return DECA_OK;
}
