/* ---- one velocity table at one configuration -------------------------------------------
 * compiler/tables/interp.py (_scalar_queries): trilinear interpolation of the unit command
 * in a cell flagged smooth, renormalised, and the cell's smallest cap; elsewhere the
 * feasible corner of largest weight (the first of equal ones) with its own cap -- of the
 * corners solved with every row (FLAG_FULL) where one weighs above DECA_FULL_WEIGHT. A
 * cell is found with a multiply and a floor per axis, no search; a query outside the grid
 * is clamped to its edge. A grid stored sparsely (export/storage.py: an interval per column
 * near the state's contact manifold) moves a query beyond the interval onto it, and
 * answers NOT_STORED where a cell's columns share no interval.
 */

#define LOOK_OK 0
#define LOOK_NONE 1          /* no feasible corner: no command                           */
#define LOOK_NOT_STORED 2    /* the cell is not stored (sparse)                          */

#define FLAG_FEASIBLE 1u     /* per node: the command is feasible                        */
#define FLAG_REGAIN 2u       /* per node: the regain direction is defined                */
#define FLAG_SMOOTH 4u       /* per cell (at its first corner): interpolate the command  */
#define FLAG_REGAIN_SMOOTH 8u
#define FLAG_FULL 16u        /* per node: feasible with no disabling row dropped         */

typedef struct {
    long node[8];            /* the cell's corners' storage indices, interp.py's order   */
    double w[3];             /* the fractions along x, y, alpha                          */
    int clamped;             /* q beyond the grid (moved onto it)                        */
    int band;                /* q beyond the stored band (moved onto it; sparse only)    */
    int stored;              /* 0: the cell is not stored (sparse only)                  */
} deca_cell;

/* one axis: f in steps from the first node -> the cell's first node and the fraction;
 * 1 if clamped beyond the 1e-9 tolerance (interp.py's rule) */
static int cell_axis(double f, double top, double *ci, double *w)
{
    if (0.0 <= f && f < top) {
        /* Python's f % 1.0 and f - f % 1.0: for 0 <= f < top both are exact, the
           fraction f - floor(f) and floor(f) itself, here floor as a truncation (f >= 0)
           -- fmod would cost more than the rest of the lookup. +0.0 added: -0.0 % 1.0
           is +0.0 in Python */
        double i = (double)(long)f;
        *w = (f - i) + 0.0;
        *ci = f - *w;
        return 0;
    }
    if (f < 0.0) {
        *ci = 0.0;
        *w = 0.0;
        return f < -1e-9;
    }
    if (f >= top) {
        *ci = top - 1.0;
        *w = 1.0;
        return f > top + 1e-9;
    }
    *ci = 0.0;                        /* NaN: rejected before, kept inside regardless */
    *w = 0.0;
    return 1;
}

/* the cell of (x, y, a) and its 8 corners' storage indices. Sparse (g->axis >= 0): nodes
 * are kept as one interval per column along g->axis; a cell beyond its four columns'
 * common interval is moved onto its edge along that axis (cell->band), a cell whose
 * columns share none is not stored */
static void grid_cell(const deca_grid *g, double x, double y, double a, deca_cell *cell)
{
    double ci[3];
    long idx[3];
    int c = 0, di, dj, dk, k;
    cell->clamped = cell_axis((x - g->lo[0]) * g->inv[0], g->top[0], &ci[0], &cell->w[0]);
    cell->clamped |= cell_axis((y - g->lo[1]) * g->inv[1], g->top[1], &ci[1], &cell->w[1]);
    cell->clamped |= cell_axis((a - g->lo[2]) * g->inv[2], g->top[2], &ci[2], &cell->w[2]);
    for (k = 0; k < 3; ++k) idx[k] = (long)ci[k];
    cell->stored = 1;
    cell->band = 0;
    if (g->axis < 0) {
        for (di = 0; di < 2; ++di)
            for (dj = 0; dj < 2; ++dj)
                for (dk = 0; dk < 2; ++dk)
                    cell->node[c++] = ((idx[0] + di) * g->n[1] + idx[1] + dj) * g->n[2]
                                      + idx[2] + dk;
    } else {
        int ax = g->axis, p = ax == 0 ? 1 : 0, r = ax == 2 ? 1 : 2, dp, dr;
        long lo = 0, hi = g->n[ax] - 1, col[2][2];
        for (dp = 0; dp < 2; ++dp)
            for (dr = 0; dr < 2; ++dr) {
                long cl = (idx[p] + dp) * g->n[r] + idx[r] + dr;
                long first = g->col_lo[cl], last = first + (long)g->col_n[cl] - 1;
                col[dp][dr] = cl;
                if (first > lo) lo = first;
                if (last < hi) hi = last;
            }
        if (hi - 1 < lo) {                    /* no common interval: not stored */
            cell->stored = 0;
            return;
        }
        if (idx[ax] < lo) {                   /* below the band: onto its first cell */
            idx[ax] = lo;
            cell->w[ax] = 0.0;
            cell->band = 1;
        } else if (idx[ax] > hi - 1) {        /* above it: onto its last */
            idx[ax] = hi - 1;
            cell->w[ax] = 1.0;
            cell->band = 1;
        }
        for (di = 0; di < 2; ++di)
            for (dj = 0; dj < 2; ++dj)
                for (dk = 0; dk < 2; ++dk) {
                    long at[3], cl;
                    at[0] = idx[0] + di;
                    at[1] = idx[1] + dj;
                    at[2] = idx[2] + dk;
                    cl = col[at[p] - idx[p]][at[r] - idx[r]];
                    cell->node[c++] = (long)g->col_start[cl] + at[ax] - g->col_lo[cl];
                }
    }
}

/* the trilinear weights of the cell's 8 corners, interp.py's products in its order */
static void cell_weights(const deca_cell *cell, double w[8])
{
    double wx = cell->w[0], wy = cell->w[1], wa = cell->w[2];
    double vx = 1.0 - wx, vy = 1.0 - wy, va = 1.0 - wa, p;
    p = vx * vy;
    w[0] = p * va;
    w[1] = p * wa;
    p = vx * wy;
    w[2] = p * va;
    w[3] = p * wa;
    p = wx * vy;
    w[4] = p * va;
    w[5] = p * wa;
    p = wx * wy;
    w[6] = p * va;
    w[7] = p * wa;
}

/* the corner with every bit of `flag` of largest weight above `above`, the first of equal
 * ones; -1: none */
static long cell_nearest(const deca_grid *g, const deca_cell *cell, unsigned flag,
                         double above)
{
    double top = above, wc[8];
    long best = -1;
    int c;
    cell_weights(cell, wc);
    for (c = 0; c < 8; ++c) {
        if ((g->flags[cell->node[c]] & flag) != flag) continue;
        if (wc[c] > top) {
            best = cell->node[c];
            top = wc[c];
        }
    }
    return best;
}

static double cell_min_cap(const DECA_V_T *v, const deca_cell *cell)
{
    double m = DECA_V(v[cell->node[0]]);
    int c;
    for (c = 1; c < 8; ++c) {
        double x = DECA_V(v[cell->node[c]]);
        if (x < m) m = x;             /* numpy.minimum: NaN-free, order-free */
    }
    return m;
}

/* the command of grid g at (x, y, a): u (unit, u-space), its cap, whether interpolated */
static int grid_command(const deca_grid *g, double x, double y, double a, double u[3],
                        double *cap, int *interpolated, int *clamped, int *band)
{
    deca_cell cell;
    grid_cell(g, x, y, a, &cell);
    *clamped = cell.clamped;
    *band = cell.band;
    if (!cell.stored) return LOOK_NOT_STORED;
    if (g->flags[cell.node[0]] & FLAG_SMOOTH) {
        double w[8], ux, uy, ua, n;
        const DECA_U_T *U = g->u;
        const long *nd = cell.node;
        cell_weights(&cell, w);
#define DECA_SUM(k) (w[0] * DECA_U(U[3 * nd[0] + k]) + w[1] * DECA_U(U[3 * nd[1] + k]) \
        + w[2] * DECA_U(U[3 * nd[2] + k]) + w[3] * DECA_U(U[3 * nd[3] + k])            \
        + w[4] * DECA_U(U[3 * nd[4] + k]) + w[5] * DECA_U(U[3 * nd[5] + k])            \
        + w[6] * DECA_U(U[3 * nd[6] + k]) + w[7] * DECA_U(U[3 * nd[7] + k]))
        ux = DECA_SUM(0);
        uy = DECA_SUM(1);
        ua = DECA_SUM(2);
#undef DECA_SUM
        n = sqrt(ux * ux + uy * uy + ua * ua);
        u[0] = ux / n;
        u[1] = uy / n;
        u[2] = ua / n;
        *cap = cell_min_cap(g->v, &cell);
        *interpolated = 1;
        return LOOK_OK;
    } else {
        long b = cell_nearest(g, &cell, FLAG_FEASIBLE | FLAG_FULL, DECA_FULL_WEIGHT);
        if (b < 0) b = cell_nearest(g, &cell, FLAG_FEASIBLE, -1.0);
        if (b < 0) return LOOK_NONE;
        u[0] = DECA_U(g->u[3 * b]);
        u[1] = DECA_U(g->u[3 * b + 1]);
        u[2] = DECA_U(g->u[3 * b + 2]);
        *cap = DECA_V(g->v[b]);
        *interpolated = 0;
        return LOOK_OK;
    }
}

/* mm/s: the cap of the command (regain = 0) or of the regain move (1) at (x, y, a);
 * infinite where no corner is feasible; the touch speed in a cell not stored. *moved:
 * LOOK_NOT_STORED bit 2, beyond the stored band (moved onto it) bit 1 -- sparse only */
static double grid_cap(const deca_grid *g, int regain, double x, double y, double a,
                       int *moved)
{
    deca_cell cell;
    long b;
    grid_cell(g, x, y, a, &cell);
    if (!cell.stored) {
        *moved |= 2;
        return DECA_TOUCH_SPEED;
    }
    if (cell.band) *moved |= 1;
    if (g->flags[cell.node[0]] & (regain ? FLAG_REGAIN_SMOOTH : FLAG_SMOOTH))
        return cell_min_cap(regain ? g->rv : g->v, &cell);
    b = regain ? -1 : cell_nearest(g, &cell, FLAG_FEASIBLE | FLAG_FULL, DECA_FULL_WEIGHT);
    if (b < 0) b = cell_nearest(g, &cell, regain ? FLAG_REGAIN : FLAG_FEASIBLE, -1.0);
    if (b < 0) return HUGE_VAL;
    return DECA_V(regain ? g->rv[b] : g->v[b]);
}

static int grid_covers(const deca_grid *g, double x, double y, double a)
{
    return g->lo[0] <= x && x <= g->hi[0] && g->lo[1] <= y && y <= g->hi[1]
        && g->lo[2] <= a && a <= g->hi[2];
}
