/* ---- the calibration estimate from contact events --------------------------------------
 * runtime/localise.py, operation for operation: an extended Kalman filter on the fixture's
 * offset e; every pair of the recognised contact state is an equation h_p = 0, every pair
 * the estimate puts inside the other body a bound, a pair lost at its surface's end a
 * bound at that end. The constants are the Python module's (exported with the tables).
 */

static void mat_vec(const double P[3][3], const double v[3], double out[3])
{
    int i;
    for (i = 0; i < 3; ++i) out[i] = P[i][0] * v[0] + P[i][1] * v[1] + P[i][2] * v[2];
}

/* cos and sin of the estimate's angle and of its negative, recomputed only when the
 * angle changed (bit for bit: -0.0 is not 0.0 to sin) -- most decisions measure nothing */
static const double *e_trig(deca_state *s)
{
    if (!s->has_trig || memcmp(&s->trig_angle, &s->e[2], sizeof(double)) != 0) {
        s->trig_angle = s->e[2];
        s->trig[0] = cos(s->e[2]);
        s->trig[1] = sin(s->e[2]);
        s->trig[2] = cos(-s->e[2]);
        s->trig[3] = sin(-s->e[2]);
        s->has_trig = 1;
    }
    return s->trig;
}

static void dq_de(deca_state *s, const double q[3], double D[3][3])
{
    const double *tr = e_trig(s);
    double c = tr[0], sn = tr[1];
    D[0][0] = -c;  D[0][1] = -sn; D[0][2] = q[1];
    D[1][0] = sn;  D[1][1] = -c;  D[1][2] = -q[0];
    D[2][0] = 0.0; D[2][1] = 0.0; D[2][2] = -1.0;
}

static void h_row(deca_state *s, const double a[3], const double q[3], double H[3])
{
    double D[3][3];
    int j;
    dq_de(s, q, D);
    for (j = 0; j < 3; ++j) H[j] = a[0] * D[0][j] + a[1] * D[1][j] + a[2] * D[2][j];
}

/* e^-1 o q_bel: runtime/calibration.py invert, with the cached cos and sin */
static void loc_correct(deca_state *s, const double q_bel[3], double q[3])
{
    const double *tr = e_trig(s);
    double c = tr[0], sn = tr[1], dx = q_bel[0] - s->e[0], dy = q_bel[1] - s->e[1];
    q[0] = c * dx + sn * dy;
    q[1] = -sn * dx + c * dy;
    q[2] = q_bel[2] - s->e[2];
}

/* rotate(+e[2], v) (sign 1: to the robot's frame) or rotate(-e[2], v) (sign -1) */
static void loc_rotate(deca_state *s, int sign, const double v[3], double out[3])
{
    const double *tr = e_trig(s);
    double c = sign > 0 ? tr[0] : tr[2], sn = sign > 0 ? tr[1] : tr[3];
    double x = c * v[0] - sn * v[1], y = sn * v[0] + c * v[1];
    out[0] = x;
    out[1] = y;
    out[2] = v[2];
}

static double loc_margin(deca_state *s, const double q[3], const double dir[3])
{
    double dx = dir[0], dy = dir[1], da = dir[2] * DECA_LEVER, n, w0, w1, w2, D[3][3];
    double g[3], Pg[3], var;
    n = sqrt(dx * dx + dy * dy + da * da);
    if (n == 0.0) return 0.0;
    w0 = dx / n;
    w1 = dy / n;
    w2 = da / n / DECA_LEVER;
    dq_de(s, q, D);
    g[0] = D[0][0] * w0 + D[1][0] * w1;
    g[1] = D[0][1] * w0 + D[1][1] * w1;
    g[2] = D[0][2] * w0 + D[1][2] * w1 - w2;
    mat_vec((const double (*)[3])s->P, g, Pg);
    var = g[0] * Pg[0] + g[1] * Pg[1] + g[2] * Pg[2];
    return DECA_MARGIN_SIGMAS * sqrt(py_max(var, 0.0));
}

static double moved(const double a[3], const double b[3])
{
    double dx = b[0] - a[0], dy = b[1] - a[1], da = (b[2] - a[2]) * DECA_LEVER;
    return sqrt(dx * dx + dy * dy + da * da);
}

/* the scalar update 0 = h + H de (H = a dq/de at q); 0 if gated out. pair < 0: none */
static int loc_measure(deca_state *s, double h, const double a[3], const double q[3],
                       double r, int gate, int pair, int keep_covariance)
{
    double H[3], PH[3], S, K[3], step[3], room, scale = 1.0;
    int k, i, j;
    h_row(s, a, q, H);
    mat_vec((const double (*)[3])s->P, H, PH);
    S = H[0] * PH[0] + H[1] * PH[1] + H[2] * PH[2] + r;
    if (gate && h * h > DECA_GATE * DECA_GATE * S) {
        s->events[DECA_EV_LOCALISE_REJECT]++;
        if (pair < 0) return 0;
        if (++s->pair[pair].rejects >= DECA_REJECTS_TO_INFLATE) {
            s->events[DECA_EV_LOCALISE_INFLATE]++;
            s->pair[pair].rejects = 0;
            for (k = 0; k < 3; ++k) s->P[k][k] += s->box[k] * s->box[k] / 12.0;
        }
        return 0;
    }
    if (pair >= 0) s->pair[pair].rejects = 0;
    for (k = 0; k < 3; ++k) {
        K[k] = PH[k] / S;
        step[k] = -K[k] * h;
    }
    room = keep_covariance ? 1.0 : DECA_EQUALITY_ROOM;
    for (k = 0; k < 3; ++k) {
        double b = room * s->box[k], target = s->e[k] + step[k];
        if (fabs(target) > b && step[k] != 0.0 && b > 0.0)
            scale = py_min(scale, py_max(0.0, (copysign(b, target) - s->e[k]) / step[k]));
    }
    for (k = 0; k < 3; ++k) {
        double b = room * s->box[k];
        s->e[k] = py_min(py_max(s->e[k] + scale * step[k], -b), b);
    }
    if (!keep_covariance) {
        double P[3][3];
        for (i = 0; i < 3; ++i)
            for (j = 0; j < 3; ++j) P[i][j] = s->P[i][j] - K[i] * PH[j];
        for (i = 0; i < 3; ++i)
            for (j = 0; j < 3; ++j) s->P[i][j] = P[i][j];
        s->events[DECA_EV_LOCALISE_UPDATE]++;
    }
    return 1;
}

/* d(L t)/dq of pair i at q: central differences */
static void along_gradient(int i, const double q[3], double grad[3])
{
    double L = DECA_PAIRS[i].L, step = 1e-4, h, a[3], t_hi, t_lo;
    int k;
    for (k = 0; k < 3; ++k) {
        double lo[3], hi[3];
        lo[0] = hi[0] = q[0];
        lo[1] = hi[1] = q[1];
        lo[2] = hi[2] = q[2];
        lo[k] -= step;
        hi[k] += step;
        pair_evaluate(i, cos(hi[2]), sin(hi[2]), hi[0], hi[1], &h, a, &t_hi);
        pair_evaluate(i, cos(lo[2]), sin(lo[2]), lo[0], lo[1], &h, a, &t_lo);
        grad[k] = L * (t_hi - t_lo) / (2 * step);
    }
}

static int point_inside(double x, double y, const double *xy, int n)
{
    int inside = 0, k;
    for (k = 0; k < n; ++k) {
        double x0 = xy[2 * k], y0 = xy[2 * k + 1];
        double x1 = xy[2 * ((k + 1) % n)], y1 = xy[2 * ((k + 1) % n) + 1];
        if (((y0 > y) != (y1 > y)) && x < x0 + (y - y0) * (x1 - x0) / (y1 - y0))
            inside = !inside;
    }
    return inside;
}

static double boundary_distance(double x, double y, const double *xy, int n)
{
    double best = HUGE_VAL;
    int k;
    for (k = 0; k < n; ++k) {
        double x0 = xy[2 * k], y0 = xy[2 * k + 1];
        double ux = xy[2 * ((k + 1) % n)] - x0, uy = xy[2 * ((k + 1) % n) + 1] - y0;
        double L2 = ux * ux + uy * uy, t, dx, dy;
        t = L2 == 0.0 ? 0.0
            : py_min(py_max(((x - x0) * ux + (y - y0) * uy) / L2, 0.0), 1.0);
        dx = x - x0 - t * ux;
        dy = y - y0 - t * uy;
        best = py_min(best, sqrt(dx * dx + dy * dy));
    }
    return best;
}

/* mm: how deep pair i's vertex lies inside the other body (0 outside it) */
static double vertex_depth(int i, double c, double s, const double q[3])
{
    const deca_pair_data *p = &DECA_PAIRS[i];
    const double *xy;
    const int32_t *start;
    double x, y, depth = 0.0;
    int npoly, k;
    if (p->w) {
        x = q[0] + c * p->v0 - s * p->v1;
        y = q[1] + s * p->v0 + c * p->v1;
        xy = DECA_FIXTURE_XY;
        start = DECA_FIXTURE_START;
        npoly = DECA_N_FIXTURE_POLYS;
    } else {
        double dx = p->v0 - q[0], dy = p->v1 - q[1];
        x = c * dx + s * dy;
        y = -s * dx + c * dy;
        xy = DECA_WORKPIECE_XY;
        start = DECA_WORKPIECE_START;
        npoly = DECA_N_WORKPIECE_POLYS;
    }
    for (k = 0; k < npoly; ++k) {
        const double *poly = xy + 2 * start[k];
        int n = start[k + 1] - start[k];
        if (point_inside(x, y, poly, n)) depth = py_max(depth, boundary_distance(x, y, poly, n));
    }
    return depth;
}

static double pair_room(const deca_state *s, int i, double h, double tt)
{
    double L = DECA_PAIRS[i].L, along = tt * L, dx, dy;
    dx = py_max(py_max(0.0, -along), along - L);
    dy = py_max(py_max(0.0, h + DECA_PENETRATION), -s->depth - h);
    return sqrt(dx * dx + dy * dy);
}

static double pair_radius(int i, double x, double y)
{
    const deca_pair_data *p = &DECA_PAIRS[i];
    if (p->w) return p->radius;
    return sqrt(pow(p->v0 - x, 2.0) + pow(p->v1 - y, 2.0));
}

/* the pair outside the marking that the estimate puts deepest behind its surface, by the
 * covariance's likelihood (localise.py _penetrating); 1 with (h, a) if there is one */
static int loc_penetrating(deca_state *s, const deca_marking *m, const double q[3],
                           double *h_out, double a_out[3])
{
    double x = q[0], y = q[1], al = q[2], c = 0.0, sn = 0.0;
    double best_cost = HUGE_VAL, slack = HUGE_VAL, R_max = 0.0;
    int have_trig = 0;            /* cos and sin of al, taken when a pair is evaluated */
    uint32_t touching[DECA_VERTEX_WORDS];
    int found = 0, k, i;
    for (k = 0; k < DECA_VERTEX_WORDS; ++k) touching[k] = 0;
    FOR_PAIRS(i, m) {
        int v = DECA_PAIRS[i].vertex;
        touching[v >> 5] |= 1u << (v & 31);
    }
    if (s->has_clear && marking_equal(&s->clear_marking, m)) {
        double dp = fabs(x - s->clear[0]) + fabs(y - s->clear[1]);
        if (dp + fabs(al - s->clear[2]) * (s->clear[4] + dp) < s->clear[3]) return 0;
    }
    for (k = 0; k < DECA_N_CAP_PAIRS; ++k) {
        deca_pair_memory *mem;
        double h, a[3], tt, room, R, H[3], PH[3], S, cost;
        int v;
        i = DECA_CAP_PAIRS[k];
        v = DECA_PAIRS[i].vertex;
        if (marking_has(m, i) || ((touching[v >> 5] >> (v & 31)) & 1u)) continue;
        mem = &s->pair[i];
        if (mem->has_skip) {
            double dp = fabs(x - mem->skip[0]) + fabs(y - mem->skip[1]);
            double mv = dp + fabs(al - mem->skip[2]) * (mem->skip[4] + dp);
            if (mv < mem->skip[3]) {
                slack = py_min(slack, mem->skip[3] - mv);
                R_max = py_max(R_max, mem->skip[4] + dp);
                continue;
            }
        }
        if (!have_trig) {
            c = cos(al);
            sn = sin(al);
            have_trig = 1;
        }
        pair_evaluate(i, c, sn, x, y, &h, a, &tt);
        room = pair_room(s, i, h, tt);
        R = pair_radius(i, x, y);
        mem->skip[0] = x;
        mem->skip[1] = y;
        mem->skip[2] = al;
        mem->skip[3] = room;
        mem->skip[4] = R;
        mem->has_skip = 1;
        slack = py_min(slack, room);
        R_max = py_max(R_max, R);
        if (!(-s->depth < h && h < -DECA_PENETRATION && 0.0 <= tt && tt <= 1.0)) continue;
        if (vertex_depth(i, c, sn, q) <= DECA_PENETRATION) continue;
        h_row(s, a, q, H);
        mat_vec((const double (*)[3])s->P, H, PH);
        S = 0.0 + H[0] * PH[0] + H[1] * PH[1] + H[2] * PH[2] + DECA_CONTACT_VAR;
        cost = h * h / S;
        if (cost < best_cost) {
            found = 1;
            best_cost = cost;
            *h_out = h;
            a_out[0] = a[0];
            a_out[1] = a[1];
            a_out[2] = a[2];
        }
    }
    s->has_clear = !found;
    if (!found) {
        s->clear_marking = *m;
        s->clear[0] = x;
        s->clear[1] = y;
        s->clear[2] = al;
        s->clear[3] = slack;
        s->clear[4] = R_max;
    }
    return found;
}

/* pairs lost while their vertex slid toward a surface's end: the vertex at that end */
static void loc_slid_off(deca_state *s, const deca_marking *lost, const double qb_before[3],
                         const double q_bel[3])
{
    int i;
    FOR_PAIRS(i, lost) {
        double before[3], q[3], h, a[3], t0, t1, end, L, grad[3];
        loc_correct(s, qb_before, before);
        loc_correct(s, q_bel, q);
        pair_evaluate(i, cos(before[2]), sin(before[2]), before[0], before[1], &h, a, &t0);
        pair_evaluate(i, cos(q[2]), sin(q[2]), q[0], q[1], &h, a, &t1);
        if (!(0.0 <= t1 && t1 <= 1.0) || t1 == t0) continue;
        end = t1 > t0 ? 1.0 : 0.0;
        L = DECA_PAIRS[i].L;
        along_gradient(i, q, grad);
        if (loc_measure(s, L * (t1 - end), grad, q, DECA_CONTACT_VAR, 1, -1, 1))
            s->events[DECA_EV_LOCALISE_SLID_OFF]++;
    }
}

static void loc_reset(deca_state *s)
{
    int i, j;
    for (i = 0; i < 3; ++i) {
        s->e[i] = 0.0;
        for (j = 0; j < 3; ++j) s->P[i][j] = i == j ? s->box[i] * s->box[i] / 3.0 : 0.0;
    }
    s->has_t = s->has_prev = s->has_clear = 0;
    for (i = 0; i < DECA_N_PAIRS; ++i) {
        s->pair[i].has_last = s->pair[i].has_since = s->pair[i].has_skip = 0;
        s->pair[i].rejects = 0;
    }
}

/* one decision's measurement: marking m recognised at the believed q_bel at time t */
static void loc_update(deca_state *s, const deca_marking *m, const double q_bel[3], double t)
{
    double q[3], h, a[3], tt;
    deca_marking lost;
    int i, k, any = 0;
    if (s->has_t && t > s->t_prev) {
        double dt = t - s->t_prev;
        for (k = 0; k < 3; ++k) s->P[k][k] += s->drift[k] * dt;
    }
    s->t_prev = t;
    s->has_t = 1;
    /* the pairs lost since the last update: every pair with a memory of being in the
       marking is one of the last marking's */
    for (k = 0; k < DECA_MARKING_WORDS; ++k) {
        lost.bits[k] = s->has_prev ? s->prev_marking.bits[k] & ~m->bits[k] : 0u;
        any |= lost.bits[k] != 0;
    }
    if (any) loc_slid_off(s, &lost, s->prev_q, q_bel);
    s->prev_marking = *m;
    s->prev_q[0] = q_bel[0];
    s->prev_q[1] = q_bel[1];
    s->prev_q[2] = q_bel[2];
    s->has_prev = 1;
    FOR_PAIRS(i, m) {
        deca_pair_memory *mem = &s->pair[i];
        double L;
        if (!mem->has_since) {
            mem->since = t;
            mem->has_since = 1;
        }
        if (t - mem->since < DECA_SETTLE) continue;
        if (mem->has_last && moved(mem->last_q, q_bel) < DECA_RESAMPLE) continue;
        loc_correct(s, q_bel, q);
        pair_evaluate(i, cos(q[2]), sin(q[2]), q[0], q[1], &h, a, &tt);
        L = DECA_PAIRS[i].L;
        if (!(-DECA_END_SLACK / L <= tt && tt <= 1.0 + DECA_END_SLACK / L)) {
            double grad[3];
            along_gradient(i, q, grad);
            if (!loc_measure(s, L * (tt - py_min(py_max(tt, 0.0), 1.0)), grad, q,
                             DECA_CONTACT_VAR, 1, i, 1))
                continue;
            s->events[DECA_EV_LOCALISE_SEARCH]++;
            loc_correct(s, q_bel, q);
            pair_evaluate(i, cos(q[2]), sin(q[2]), q[0], q[1], &h, a, &tt);
        }
        if (loc_measure(s, h, a, q, DECA_CONTACT_VAR, 1, i, 0)) {
            mem->last_q[0] = q_bel[0];
            mem->last_q[1] = q_bel[1];
            mem->last_q[2] = q_bel[2];
            mem->has_last = 1;
        }
    }
    FOR_PAIRS(i, &lost) s->pair[i].has_last = s->pair[i].has_since = 0;
    loc_correct(s, q_bel, q);
    if (loc_penetrating(s, m, q, &h, a)) {
        s->events[DECA_EV_LOCALISE_SEARCH]++;
        loc_measure(s, h, a, q, DECA_CONTACT_VAR, 0, -1, 1);
    }
}
