/* ---- the goal: stop at the goal pose, or seat into it first: runtime/stopping.py (the
 * pose rule) and runtime/seat.py (the guarded seat), in the same order of operations
 */


/* the speed at which a command bound for the goal turns the part at most GOAL_TURN of the
 * goal's angular tolerance during one loop delay, plus gap / BRAKE_TIME rad/s with gap the
 * angle left to the goal pose (stopping.py: goal_turn_cap) */
static double goal_turn_cap(double speed, double ua, double lead, double gap)
{
    double turn;
    if (lead <= 0.0 || ua == 0.0) return speed;
    turn = (DECA_GOAL_TURN * DECA_GOAL_TOL[2] / lead + gap / DECA_BRAKE_TIME) * DECA_LEVER
           / fabs(ua);
    return turn < speed ? turn : speed;
}

/* an orthonormal basis (u-space) of the normals of `pairs` at q; a normal within
 * FREE_ANGLE of the span of those before it adds nothing (runtime/seat.py: _normals) */
static int pair_normals(const deca_marking *pairs, const double q[3], double basis[3][3])
{
    double c = cos(q[2]), sn = sin(q[2]), x = q[0], y = q[1];
    int nb = 0, i, b, k;
    FOR_PAIRS(i, pairs) {
        double h, a[3], t, n[3], norm0, norm;
        pair_evaluate(i, c, sn, x, y, &h, a, &t);
        n[0] = a[0];
        n[1] = a[1];
        n[2] = a[2] / DECA_LEVER;
        norm0 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (b = 0; b < nb; ++b) {
            double d = n[0] * basis[b][0] + n[1] * basis[b][1] + n[2] * basis[b][2];
            for (k = 0; k < 3; ++k) n[k] = n[k] - d * basis[b][k];
        }
        norm = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (norm > DECA_FREE_ANGLE * norm0 && nb < 3) {
            for (k = 0; k < 3; ++k) basis[nb][k] = n[k] / norm;
            ++nb;
        }
    }
    return nb;
}

static void off_normals(double basis[3][3], int nb, double v[3])     /* seat._off_normals */
{
    int b, k;
    for (b = 0; b < nb; ++b) {
        double d = v[0] * basis[b][0] + v[1] * basis[b][1] + v[2] * basis[b][2];
        for (k = 0; k < 3; ++k) v[k] = v[k] - d * basis[b][k];
    }
}

/* the goal's lost pairs closed in the box (seat.py: _seat_close), off the normals of the
 * goal pairs still made unless less than CLOSE_ANGLE is left of the direction */
static int seat_close(deca_state *s, const deca_marking *m, const double q[3],
                      double err[3])
{
    deca_marking missing, keep;
    double u[3], reach;
    int k, any = 0;
    if (!s->localise) return 0;
    for (k = 0; k < DECA_MARKING_WORDS; ++k) {
        missing.bits[k] = DECA_GOAL.bits[k] & ~m->bits[k];
        keep.bits[k] = DECA_GOAL.bits[k] & m->bits[k];
        any |= missing.bits[k] != 0;
    }
    if (!any || !regain_direction(&missing, q[0], q[1], q[2], u)) return 0;
    if (!marking_empty(&keep)) {
        double basis[3][3], v[3], n;
        int nb = pair_normals(&keep, q, basis);
        for (k = 0; k < 3; ++k) v[k] = u[k];
        off_normals(basis, nb, v);
        n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (n > DECA_CLOSE_ANGLE)
            for (k = 0; k < 3; ++k) u[k] = v[k] / n;
    }
    reach = 2.0 * DECA_SEAT_TIME * DECA_SEAT_FLOOR;
    err[0] = u[0] * reach;
    err[1] = u[1] * reach;
    err[2] = u[2] / DECA_LEVER * reach;
    return 1;
}

static double marking_gap_min(const deca_marking *m, const double q[3])  /* seat.py: _gap_min */
{
    double c = cos(q[2]), sn = sin(q[2]), gap = HUGE_VAL, g[3];
    int i, first = 1;
    FOR_PAIRS(i, m) {
        double d = pair_segment(i, c, sn, q[0], q[1], g);
        if (first || d < gap) gap = d;
        first = 0;
    }
    return gap;
}

/* the localiser's margin along the direction that closes `pairs` (seat.py: _closing_spread) */
static double closing_spread(deca_state *s, const deca_marking *pairs, const double q[3])
{
    double u[3], d[3];
    if (!s->localise) return 0.0;
    if (!regain_direction(pairs, q[0], q[1], q[2], u)) return 0.0;
    d[0] = u[0];
    d[1] = u[1];
    d[2] = u[2] / DECA_LEVER;
    return loc_margin(s, q, d);
}

/* the goal's lost pairs closed, the made ones kept (regain.py _regain_toward, mode seat) */
static void seat_regain(deca_state *s, const deca_marking *missing, const deca_marking *keep,
                        const double q[3], deca_command *c)
{
    double u[3], p[3], unit[3], cap, speed, x = q[0], y = q[1], a = q[2];
    int k;
    if (!regain_direction(missing, x, y, a, u)) {
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_HOLD);
        return;
    }
    if (!marking_empty(keep)) {
        double basis[3][3], v[3], n;
        int nb = pair_normals(keep, q, basis);
        for (k = 0; k < 3; ++k) v[k] = u[k];
        off_normals(basis, nb, v);
        n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (n > DECA_FREE_ANGLE)
            for (k = 0; k < 3; ++k) u[k] = v[k] / n;
    }
    lead_point(s, q, p);
    unit[0] = u[0];
    unit[1] = u[1];
    unit[2] = u[2] / DECA_LEVER;
    cap = py_min(cap_free(q, unit, s->speed), cap_free(p, unit, s->speed));
    cap = spread_cap(s, cap, q, unit);
    speed = part_brake(s, u, py_min(s->speed, cap), DECA_EV_REGAIN_BRAKE);
    put(s, c, u[0] * speed, u[1] * speed, u[2] / DECA_LEVER * speed, DECA_MODE_SEAT);
}

/* the seat as guarded moves (seat.py: _seat_guarded): 1 with a command, 0 for the pose rule */
static int seat_guarded(deca_state *s, const deca_marking *m, const double q[3],
                        deca_command *c)
{
    deca_marking missing, keep;
    double x = q[0], y = q[1], a = q[2], err[3], v[3], basis[3][3], el, dist, speed;
    double unit[3], p[3], cap;
    double gx = DECA_GOAL_POSE[0], gy = DECA_GOAL_POSE[1], ga = DECA_GOAL_POSE[2];
    double hx = 0.5 * DECA_GOAL_TOL[0], hy = 0.5 * DECA_GOAL_TOL[1];
    double ha = 0.5 * DECA_GOAL_TOL[2];
    int k, any = 0, nb;
    for (k = 0; k < DECA_MARKING_WORDS; ++k) {
        missing.bits[k] = DECA_GOAL.bits[k] & ~m->bits[k];
        keep.bits[k] = DECA_GOAL.bits[k] & m->bits[k];
        any |= missing.bits[k] != 0;
    }
    if (any) {
        if ((!marking_empty(&keep) && DECA_HAS_IMPEDANCE)
            || marking_gap_min(&missing, q) <= closing_spread(s, &missing, q)) {
            s->seating = 1;
            return 0;
        }
        s->events[DECA_EV_SEAT]++;
        s->seating = 1;
        seat_regain(s, &missing, &keep, q, c);
        return 1;
    }
    s->events[DECA_EV_SEAT]++;
    s->seating = 1;
    err[0] = py_min(py_max(x, gx - hx), gx + hx) - x;
    err[1] = py_min(py_max(y, gy - hy), gy + hy) - y;
    err[2] = py_min(py_max(a, ga - ha), ga + ha) - a;
    v[0] = err[0];
    v[1] = err[1];
    v[2] = err[2] * DECA_LEVER;
    nb = pair_normals(&DECA_GOAL, q, basis);
    off_normals(basis, nb, v);
    err[0] = v[0];
    err[1] = v[1];
    err[2] = v[2] / DECA_LEVER;
    el = err[2] * DECA_LEVER;
    dist = sqrt(err[0] * err[0] + err[1] * err[1] + el * el);
    if (dist <= 1e-9) {
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_SEAT);
        return 1;
    }
    speed = py_min(s->speed, dist / py_max(DECA_SEAT_LAGS * s->lead, DECA_SEAT_MIN_TIME));
    /* a guarded move like any other: the approach-speed cap at q and at the lead point */
    unit[0] = err[0] / dist;
    unit[1] = err[1] / dist;
    unit[2] = err[2] / dist;
    lead_point(s, q, p);
    cap = py_min(cap_free(q, unit, s->speed), cap_free(p, unit, s->speed));
    cap = spread_cap(s, cap, q, unit);
    if (cap < speed) speed = cap;
    put(s, c, unit[0] * speed, unit[1] * speed, unit[2] * speed, DECA_MODE_SEAT);
    return 1;
}

static void at_goal(deca_state *s, const deca_marking *m, const double q[3], deca_command *c)
{
    double x = q[0], y = q[1], a = q[2], err[3], floor = 0.0, el, dist, speed;
    double gx = DECA_GOAL_POSE[0], gy = DECA_GOAL_POSE[1], ga = DECA_GOAL_POSE[2];
    int made = marking_subset(&DECA_GOAL, m);
    int inside = !DECA_HAS_TOLERANCE
        || (fabs(gx - x) <= DECA_GOAL_TOL[0] && fabs(gy - y) <= DECA_GOAL_TOL[1]
            && fabs(ga - a) <= DECA_GOAL_TOL[2]);
    if (inside && made) {
        s->events[DECA_EV_GOAL]++;
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_GOAL);
        return;
    }
    if (seat_guarded(s, m, q, c)) return;
    /* the pose rule (a goal pair lost that the estimate cannot tell open) */
    if (inside) {       /* in the box with a goal contact lost: toward the goal pose */
        err[0] = gx - x;
        err[1] = gy - y;
        err[2] = ga - a;
        floor = py_min(s->speed, DECA_SEAT_FLOOR);
        seat_close(s, m, q, err);
    } else {            /* to the nearest pose well inside the tolerance box */
        double hx = 0.5 * DECA_GOAL_TOL[0], hy = 0.5 * DECA_GOAL_TOL[1];
        double ha = 0.5 * DECA_GOAL_TOL[2];
        err[0] = py_min(py_max(x, gx - hx), gx + hx) - x;
        err[1] = py_min(py_max(y, gy - hy), gy + hy) - y;
        err[2] = py_min(py_max(a, ga - ha), ga + ha) - a;
    }
    s->events[DECA_EV_SEAT]++;
    s->seating = 1;
    el = err[2] * DECA_LEVER;
    dist = sqrt(err[0] * err[0] + err[1] * err[1] + el * el);
    if (dist <= 1e-9) {
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_SEAT);
        return;
    }
    speed = py_max(py_min(s->speed, dist / DECA_SEAT_TIME), floor);
    put(s, c, err[0] / dist * speed, err[1] / dist * speed, err[2] / dist * speed,
        DECA_MODE_SEAT);
}
