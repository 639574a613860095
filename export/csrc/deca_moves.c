/* ---- the moves every rule shares: put, back off, keep going, the spread cap, the
 * preload (runtime/executor.py, runtime/loading.py: spread_cap, wind_up) ---------- */

/* each component that carries the part out of the compile region no faster than its
 * distance to the face over seat_time(lead), turning back from outside no faster than it
 * came (executor._in_region) */
static void in_region(deca_state *s, double v[3])
{
    double T = py_max(DECA_SEAT_LAGS * s->lead, DECA_SEAT_MIN_TIME), lim;
    int i, hit = 0;
    for (i = 0; i < 3; ++i) {
        if (v[i] > 0.0) {
            lim = (DECA_REGION[2 * i + 1] - s->q_now[i]) / T;
            if (v[i] > lim) {
                v[i] = lim > -v[i] ? lim : -v[i];
                hit = 1;
            }
        } else if (v[i] < 0.0) {
            lim = (DECA_REGION[2 * i] - s->q_now[i]) / T;
            if (v[i] < lim) {
                v[i] = lim < -v[i] ? lim : -v[i];
                hit = 1;
            }
        }
    }
    if (hit) s->events[DECA_EV_IN_REGION]++;
}

/* where the command in force leaves the part after the loop's delay: q + last x lead */
static void lead_point(const deca_state *s, const double q[3], double p[3])
{
    p[0] = q[0] + s->last[0] * s->lead;
    p[1] = q[1] + s->last[1] * s->lead;
    p[2] = q[2] + s->last[2] * s->lead;
}

static void put(deca_state *s, deca_command *c, double qx, double qy, double qa, int mode)
{
    double v[3];
    v[0] = qx;
    v[1] = qy;
    v[2] = qa;
    in_region(s, v);
    qx = v[0];
    qy = v[1];
    qa = v[2];
    if (mode != DECA_MODE_REGAIN && mode != DECA_MODE_HOLD) s->has_lost_since = 0;
    if (mode != DECA_MODE_BACKOFF && mode != DECA_MODE_HOLD) s->backing = 0;
    s->last[0] = qx;
    s->last[1] = qy;
    s->last[2] = qa;
    c->qdot[0] = qx;
    c->qdot[1] = qy;
    c->qdot[2] = qa;
    c->transition = -1;
    c->mode = mode;
}

static int back_off(deca_state *s, double t, int why, deca_command *c)
{
    s->events[why]++;
    if (!s->backing) {               /* a new episode: reverse the last move, once */
        s->backing = 1;
        s->reverse[0] = -s->last[0];
        s->reverse[1] = -s->last[1];
        s->reverse[2] = -s->last[2];
        s->backoff_until = t + s->backoff;
    }
    if (t <= s->backoff_until)
        put(s, c, s->reverse[0], s->reverse[1], s->reverse[2], DECA_MODE_BACKOFF);
    else
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_HOLD);
    return DECA_NO_COMMAND;
}

static int keep_going(deca_state *s, double t, deca_command *c)   /* regain.py _regain */
{
    s->events[DECA_EV_LOST_CONTACT]++;
    if (!s->has_lost_since) {
        s->has_lost_since = 1;
        s->lost_since = t;
        s->kept[0] = s->last[0];
        s->kept[1] = s->last[1];
        s->kept[2] = s->last[2];
    }
    if (t - s->lost_since <= s->regain)
        put(s, c, s->kept[0], s->kept[1], s->kept[2], DECA_MODE_REGAIN);
    else
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_HOLD);
    return DECA_OK;
}

static double spread_cap(deca_state *s, double cap, const double q[3],
                         const double dir[3])
{
    double margin, shifted, floor;
    if (!s->localise) return cap;
    margin = loc_margin(s, q, dir);
    if (margin <= 0.0) return cap;
    shifted = cap - margin / DECA_BRAKE_TIME;
    floor = DECA_TOUCH_SPEED < cap ? DECA_TOUCH_SPEED : cap;
    return shifted > floor ? shifted : floor;
}

/* the part's velocity from the last two poses (robot's frame), the pose kept for the next
 * (executor.decide) */
static void note_pose(deca_state *s, const double q[3], double t, double moved[3])
{
    int k;
    if (s->has_prev_pose && t > s->prev_pose[3]) {
        for (k = 0; k < 3; ++k) moved[k] = (q[k] - s->prev_pose[k]) / (t - s->prev_pose[3]);
    } else {
        moved[0] = moved[1] = moved[2] = 0.0;
    }
    for (k = 0; k < 3; ++k) s->prev_pose[k] = q[k];
    s->prev_pose[3] = t;
    s->has_prev_pose = 1;
}

/* speed along the move u (u-space) with the part braked back to it: lowered by the part's
 * excess along u over it, not below zero, counted as `event` where it acts (regain.py
 * _braked: the regain move's and the seat's brake, and the first approach's) */
static double part_brake(deca_state *s, const double u[3], double speed, int event)
{
    double along = s->moved[0] * u[0] + s->moved[1] * u[1] + s->moved[2] * DECA_LEVER * u[2];
    if (along > speed) {
        speed = 2.0 * speed - along;
        if (speed < 0.0) speed = 0.0;
        s->events[event]++;
    }
    return speed;
}

/* the unit command without its component into each pair of m whose normal carries more
 * than the preload of the wrist wrench (runtime/loading.py wind_up) */
static void wind_up(const deca_marking *m, const double q[3], double u[3], const double wr[3])
{
    double wx = wr[0], wy = wr[1], wa = wr[2] / DECA_LEVER, c, sn, x, y;
    double ux = u[0], uy = u[1], ua = u[2], pre = DECA_PRELOAD_N;
    int i;
    if (wx * wx + wy * wy + wa * wa <= pre * pre) return;
    c = cos(q[2]);
    sn = sin(q[2]);
    x = q[0];
    y = q[1];
    FOR_PAIRS(i, m) {
        double h, a[3], t, n0, n1, n2, norm, into;
        pair_evaluate(i, c, sn, x, y, &h, a, &t);
        n0 = a[0];
        n1 = a[1];
        n2 = a[2] / DECA_LEVER;
        norm = sqrt(n0 * n0 + n1 * n1 + n2 * n2);
        if (norm < 1e-9) continue;
        n0 = n0 / norm;
        n1 = n1 / norm;
        n2 = n2 / norm;
        into = ux * n0 + uy * n1 + ua * n2;
        if (into < 0.0 && -(wx * n0 + wy * n1 + wa * n2) > pre) {
            ux = ux - into * n0;
            uy = uy - into * n1;
            ua = ua - into * n2;
        }
    }
    u[0] = ux;
    u[1] = uy;
    u[2] = ua;
}
