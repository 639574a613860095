/* ---- the contact model's geometry for one configuration --------------------------------
 * compiler/synthesis/scalar.py (Geometry.evaluate, .segment), runtime/calibration.py and
 * compiler/synthesis/impact.py's landing force for no kept contact: the same products and
 * sums in the same order as the Python reference, so that every result is bit-identical
 * (built with -ffp-contract=off: a fused multiply-add rounds once where Python rounds
 * twice). Python's min(a, b) / max(a, b) keep the first of equal values: py_min / py_max.
 */

static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

static int marking_has(const deca_marking *m, int i)
{
    return (int)((m->bits[i >> 5] >> (i & 31)) & 1u);
}

/* the first pair of m at or after i, -1 if none (a de Bruijn lookup of the lowest bit) */
static int next_pair(const deca_marking *m, int i)
{
    static const int debruijn[32] = {0, 1, 28, 2, 29, 14, 24, 3, 30, 22, 20, 15, 25, 17, 4,
                                     8, 31, 27, 13, 23, 21, 19, 16, 7, 26, 12, 18, 6, 11, 5,
                                     10, 9};
    int k;
    if (i < 0 || i >= DECA_N_PAIRS) return -1;
    k = i >> 5;
    {
        uint32_t w = m->bits[k] & (0xffffffffu << (i & 31));
        for (;;) {
            if (w) return 32 * k + debruijn[((w & (0u - w)) * 0x077CB531u) >> 27];
            if (++k >= DECA_MARKING_WORDS) return -1;
            w = m->bits[k];
        }
    }
}

#define FOR_PAIRS(i, m) for ((i) = next_pair((m), 0); (i) >= 0; (i) = next_pair((m), (i) + 1))

static int marking_equal(const deca_marking *a, const deca_marking *b)
{
    int k;
    for (k = 0; k < DECA_MARKING_WORDS; ++k)
        if (a->bits[k] != b->bits[k]) return 0;
    return 1;
}

static int marking_subset(const deca_marking *a, const deca_marking *b)  /* a <= b */
{
    int k;
    for (k = 0; k < DECA_MARKING_WORDS; ++k)
        if (a->bits[k] & ~b->bits[k]) return 0;
    return 1;
}

static int marking_empty(const deca_marking *a)
{
    int k;
    for (k = 0; k < DECA_MARKING_WORDS; ++k)
        if (a->bits[k]) return 0;
    return 1;
}

/* (h, a, t) of pair i: its distance, d h / d q, and where along its surface it lies */
static void pair_evaluate(int i, double c, double s, double x, double y,
                          double *h, double a[3], double *t)
{
    const deca_pair_data *p = &DECA_PAIRS[i];
    double v0 = p->v0, v1 = p->v1, d0 = p->d0, d1 = p->d1, u0 = p->u0, u1 = p->u1;
    double n0 = p->n0, n1 = p->n1, L = p->L;
    if (p->w) {                 /* workpiece vertex v on a fixture surface */
        double r0 = x + (c * v0 - s * v1), r1 = y + (s * v0 + c * v1);
        double e0 = r0 - d0, e1 = r1 - d1;
        a[0] = n0;
        a[1] = n1;
        a[2] = (-s * v0 - c * v1) * n0 + (c * v0 - s * v1) * n1;
        *h = e0 * n0 + e1 * n1;
        *t = (e0 * u0 + e1 * u1) / L;
    } else {                    /* fixture vertex on a workpiece surface of normal m */
        double N0 = c * n0 - s * n1, N1 = s * n0 + c * n1;
        double U0 = c * u0 - s * u1, U1 = s * u0 + c * u1;
        double V0 = v0 - x, V1 = v1 - y;
        double e0 = V0 - (c * d0 - s * d1), e1 = V1 - (s * d0 + c * d1);
        a[0] = -N0;
        a[1] = -N1;
        a[2] = V0 * (-s * n0 - c * n1) + V1 * (c * n0 - s * n1);
        *h = e0 * N0 + e1 * N1;
        *t = (e0 * U0 + e1 * U1) / L;
    }
}

/* the segment distance of pair i and its gradient (ContactModel.segment_gradients) */
static double pair_segment(int i, double c, double s, double x, double y, double g[3])
{
    const deca_pair_data *p = &DECA_PAIRS[i];
    double h, t, tc, E0, E1, r0, r1, dist, den, h0, h1;
    pair_evaluate(i, c, s, x, y, &h, g, &t);
    if (0.0 <= t && t <= 1.0) return h;
    tc = t < 0.0 ? 0.0 : 1.0;
    E0 = p->d0 + tc * p->L * p->u0;
    E1 = p->d1 + tc * p->L * p->u1;
    if (p->w) {
        double Rv0 = c * p->v0 - s * p->v1, Rv1 = s * p->v0 + c * p->v1;
        r0 = (x + Rv0) - E0;
        r1 = (y + Rv1) - E1;
        dist = sqrt(r0 * r0 + r1 * r1);
        den = py_max(dist, 1e-300);
        h0 = r0 / den;
        h1 = r1 / den;
        g[0] = h0;
        g[1] = h1;
        g[2] = h0 * -Rv1 + h1 * Rv0;
        return dist;
    }
    r0 = (p->v0 - x) - (c * E0 - s * E1);
    r1 = (p->v1 - y) - (s * E0 + c * E1);
    dist = sqrt(r0 * r0 + r1 * r1);
    den = py_max(dist, 1e-300);
    h0 = r0 / den;
    h1 = r1 / den;
    g[0] = -h0;
    g[1] = -h1;
    g[2] = -(h0 * (-s * E0 - c * E1) + h1 * (c * E0 - s * E1));
    return dist;
}

/* e^-1 o q of runtime/calibration.py (invert) */
static void frame_invert(const double e[3], const double q[3], double out[3])
{
    double c = cos(e[2]), s = sin(e[2]);
    double dx = q[0] - e[0], dy = q[1] - e[1];
    out[0] = c * dx + s * dy;
    out[1] = -s * dx + c * dy;
    out[2] = q[2] - e[2];
}

/* the unit regain direction (u-space) onto the pairs of m: the sum of the directions that
 * close each pair's segment distance fastest, in sorted-label order (pair index order);
 * 0 where they cancel (compiler/tables/regain.py regain_direction_one) */
static int regain_direction(const deca_marking *m, double x, double y, double a, double u[3])
{
    double c = cos(a), s = sin(a), ux = 0.0, uy = 0.0, ua = 0.0, g[3], n;
    int i;
    FOR_PAIRS(i, m) {
        double gx, gy, ga;
        pair_segment(i, c, s, x, y, g);
        gx = g[0];
        gy = g[1];
        ga = g[2] / DECA_LEVER;
        n = sqrt(gx * gx + gy * gy + ga * ga);
        if (n == 0.0) n = 1e-12;
        ux = ux - gx / n;
        uy = uy - gy / n;
        ua = ua - ga / n;
    }
    n = sqrt(ux * ux + uy * uy + ua * ua);
    if (n <= 1e-9) return 0;
    u[0] = ux / n;
    u[1] = uy / n;
    u[2] = ua / n;
    return 1;
}

/* the landing force per mm/s of command speed of pair i with no contact kept
 * (impact.py: Kept.of(imp, [], qd, alpha), landing_force_rate) */
static double landing_force_rate(int i, double c, double s, double x, double y,
                                 double alpha, const double qd[3])
{
    double g[3], row[3], mi[3][3], mj[3], push[3], closing, rj, sjj, lam, X, Y, ic, im;
    double gx = DECA_IMP_COG_X, gy = DECA_IMP_COG_Y;
    double lin = DECA_IMP_C + DECA_IMP_K * DECA_IMP_REACTION;
    double ang = DECA_IMP_CR + DECA_IMP_KR * DECA_IMP_REACTION;
    double ca = cos(alpha), sa = sin(alpha);
    pair_segment(i, c, s, x, y, g);
    row[0] = -g[0];
    row[1] = -g[1];
    row[2] = -g[2];
    closing = row[0] * qd[0] + row[1] * qd[1] + row[2] * qd[2];
    if (!(closing > 1e-9)) return 0.0;
    X = ca * gx - sa * gy;
    Y = sa * gx + ca * gy;
    ic = DECA_IMP_INERTIA - DECA_IMP_M * (gx * gx + gy * gy);
    im = 1.0 / DECA_IMP_M;
    mi[0][0] = im + Y * Y / ic;  mi[0][1] = -X * Y / ic;       mi[0][2] = Y / ic;
    mi[1][0] = -X * Y / ic;      mi[1][1] = im + X * X / ic;   mi[1][2] = -X / ic;
    mi[2][0] = Y / ic;           mi[2][1] = -X / ic;           mi[2][2] = 1.0 / ic;
    mj[0] = mi[0][0] * row[0] + mi[0][1] * row[1] + mi[0][2] * row[2];
    mj[1] = mi[1][0] * row[0] + mi[1][1] * row[1] + mi[1][2] * row[2];
    mj[2] = mi[2][0] * row[0] + mi[2][1] * row[1] + mi[2][2] * row[2];
    push[0] = qd[0] * lin;
    push[1] = qd[1] * lin;
    push[2] = qd[2] * ang;
    rj = mj[0] * push[0] + mj[1] * push[1] + mj[2] * push[2] + closing / DECA_IMPACT_WINDOW;
    sjj = row[0] * mj[0] + row[1] * mj[1] + row[2] * mj[2];
    lam = sjj > 0.0 ? rj / sjj : 0.0;
    lam *= 1e-3;
    return lam > 0.0 ? lam : 0.0;
}

/* mm/s: the approach-speed cap at q of the unit-speed q-velocity qd with no pair in
 * contact, over the cap pairs, as min(cap, ceiling) (scalar.py cap_one for an empty
 * marking; its nearest-first loop over the force bounds gives the same minimum as this
 * loop over all of them: a bound is never below its own distance term) */
static double cap_free(const double q[3], const double qd[3], double ceiling)
{
    double x = q[0], y = q[1], al = q[2], c = cos(al), s = sin(al);
    double px = qd[0], py = qd[1], ad = qd[2], cap = ceiling;
    double far[DECA_N_CAP_PAIRS + 1];
    int who[DECA_N_CAP_PAIRS + 1], n = 0, k;
    for (k = 0; k < DECA_N_CAP_PAIRS; ++k) {
        int i = DECA_CAP_PAIRS[k];
        const deca_pair_data *p = &DECA_PAIRS[i];
        double e0, e1, t, rate, dist, dpos, allowed;
        if (p->w) {
            double Rv0 = c * p->v0 - s * p->v1, Rv1 = s * p->v0 + c * p->v1;
            double P0 = x + Rv0, P1 = y + Rv1;
            double w0 = -(px + ad * -Rv1), w1 = -(py + ad * Rv0);
            e0 = P0 - p->d0;
            e1 = P1 - p->d1;
            t = (e0 * p->u0 + e1 * p->u1) / p->L;
            if (0.0 <= t && t <= 1.0) {
                rate = w0 * p->n0 + w1 * p->n1;
                if (rate <= 1e-9) continue;
                dist = e0 * p->n0 + e1 * p->n1;
            } else {
                double tc = t > 1.0 ? p->L : 0.0, r0 = e0 - tc * p->u0, r1 = e1 - tc * p->u1;
                double den;
                if (e0 * p->n0 + e1 * p->n1 <= -DECA_BEHIND) continue;  /* behind the line */
                dist = sqrt(r0 * r0 + r1 * r1);
                den = dist > 1e-300 ? dist : 1e-300;
                rate = w0 * (r0 / den) + w1 * (r1 / den);
                if (rate <= 1e-9) continue;
            }
        } else {
            double U0 = c * p->u0 - s * p->u1, U1 = s * p->u0 + c * p->u1;
            double N0 = c * p->n0 - s * p->n1, N1 = s * p->n0 + c * p->n1;
            double D0 = x + (c * p->d0 - s * p->d1), D1 = y + (s * p->d0 + c * p->d1);
            double C0, C1, w0, w1;
            e0 = p->v0 - D0;
            e1 = p->v1 - D1;
            t = (e0 * U0 + e1 * U1) / p->L;
            if (0.0 <= t && t <= 1.0) {
                C0 = D0 + t * p->L * U0;
                C1 = D1 + t * p->L * U1;
                w0 = px + ad * -(C1 - y);
                w1 = py + ad * (C0 - x);
                rate = w0 * N0 + w1 * N1;
                if (rate <= 1e-9) continue;
                dist = e0 * N0 + e1 * N1;
            } else {
                double tc = t > 1.0 ? p->L : 0.0, r0, r1, den;
                if (e0 * N0 + e1 * N1 <= -DECA_BEHIND) continue;        /* behind the line */
                C0 = D0 + tc * U0;
                C1 = D1 + tc * U1;
                w0 = px + ad * -(C1 - y);
                w1 = py + ad * (C0 - x);
                r0 = e0 - tc * U0;
                r1 = e1 - tc * U1;
                dist = sqrt(r0 * r0 + r1 * r1);
                den = dist > 1e-300 ? dist : 1e-300;
                rate = w0 * (r0 / den) + w1 * (r1 / den);
                if (rate <= 1e-9) continue;
            }
        }
        if (!(dist > -DECA_BEHIND)) continue;
        dpos = dist > 0.0 ? dist : 0.0;
        allowed = (DECA_TOUCH_SPEED + dpos / DECA_BRAKE_TIME) / rate;
        if (allowed < cap) cap = allowed;
        far[n] = dpos / (DECA_BRAKE_TIME * rate);
        who[n++] = i;
    }
    if (DECA_HAS_IMPEDANCE) {
        for (k = 0; k < n; ++k) {
            double kappa, bound;
            if (far[k] >= cap) continue;
            kappa = landing_force_rate(who[k], c, s, x, y, al, qd);
            if (kappa > 0.0) {
                bound = DECA_IMP_LIMIT / kappa + far[k];
                if (bound < cap) cap = bound;
            }
        }
    }
    return cap;
}
