/* ---- the decision rule ----------------------------------------------------------------
 * runtime/executor.py (NetController.decide), runtime/stopping.py (the goal and the seat)
 * and runtime/loading.py (spread_cap, wind_up), in the same order of operations. The
 * docstring of runtime/executor.py is the rule's description; each event below is counted
 * in s->events under the name it has there.
 */

/* ---- the policy ---------------------------------------------------------------------- */

static int policy_entry(deca_state *s, const deca_marking *m)
{
    int k;
    if (s->route_entry >= -1 && marking_equal(&s->route_marking, m)) return s->route_entry;
    s->route_marking = *m;
    s->route_entry = -1;
    for (k = 0; k < DECA_N_ENTRIES; ++k)
        if (marking_equal(&DECA_ENTRIES[k].marking, m)) {
            s->route_entry = k;
            break;
        }
    return s->route_entry;
}

/* the policy entry whose marking is a proper, non-empty subset of m with the least
 * cost-to-go (ties: more contacts, then the sorted labels): tableset.stand_in */
static int stand_in(const deca_marking *m)
{
    int k;
    for (k = 0; k < DECA_N_ENTRIES; ++k) {
        const deca_entry *e = &DECA_ENTRIES[DECA_STAND_IN_ORDER[k]];
        if (!marking_empty(&e->marking) && marking_subset(&e->marking, m)
            && !marking_equal(&e->marking, m))
            return DECA_STAND_IN_ORDER[k];
    }
    return -1;
}

static double marking_gap(const deca_marking *m, const double q[3])
{
    double c = cos(q[2]), sn = sin(q[2]), gap = 0.0, g[3];
    int i;
    FOR_PAIRS(i, m) {
        double d;
        d = pair_segment(i, c, sn, q[0], q[1], g);
        if (d > gap) gap = d;
    }
    return gap;
}

/* a sparse export's cap lookups moved onto the band (bit 1) or not stored (bit 2) */
static void count_moved(deca_state *s, int moved)
{
    if (moved & 1) s->events[DECA_EV_OUTSIDE_BAND]++;
    if (moved & 2) s->events[DECA_EV_NOT_STORED]++;
}

/* In a cell of two regimes the nearest corner's command may have been computed with the
 * planned pair's vertex past its surface's end: there, more than CLOSING_NEAR from it,
 * keep it if it closes that distance, else take the heaviest feasible corner whose
 * command does (executor._closing_corner) */
static void closing_corner(deca_state *s, const deca_entry *e, const deca_grid *g,
                           double x, double y, double a, double u[3], double *vmax)
{
    double gr[3], w[8], top = -1.0, d, h, tp;
    deca_cell cell;
    long best = -1;
    int i, gained = -1, n = 0, c;
    if (!marking_subset(&e->marking, &e->target) || marking_equal(&e->marking, &e->target))
        return;
    FOR_PAIRS(i, &e->target) {
        if (!marking_has(&e->marking, i)) {
            gained = i;
            ++n;
        }
    }
    if (n != 1) return;
    pair_evaluate(gained, cos(a), sin(a), x, y, &h, gr, &tp);
    if (0.0 <= tp && tp <= 1.0) return;       /* within the segment's span */
    d = pair_segment(gained, cos(a), sin(a), x, y, gr);
    if (d <= DECA_CLOSING_NEAR) return;
    if (gr[0] * u[0] + gr[1] * u[1] + gr[2] * u[2] / DECA_LEVER < -DECA_CLOSING_EPS) return;
    grid_cell(g, x, y, a, &cell);
    cell_weights(&cell, w);
    for (c = 0; c < 8; ++c) {
        long nd = cell.node[c];
        double cx, cy, ca;
        if (!(g->flags[nd] & FLAG_FEASIBLE)) continue;
        cx = DECA_U(g->u[3 * nd]);
        cy = DECA_U(g->u[3 * nd + 1]);
        ca = DECA_U(g->u[3 * nd + 2]);
        if (!(gr[0] * cx + gr[1] * cy + gr[2] * ca / DECA_LEVER < -DECA_CLOSING_EPS)) continue;
        if (best < 0 || w[c] > top) {
            best = nd;
            top = w[c];
        }
    }
    if (best < 0) return;
    u[0] = DECA_U(g->u[3 * best]);
    u[1] = DECA_U(g->u[3 * best + 1]);
    u[2] = DECA_U(g->u[3 * best + 2]);
    *vmax = DECA_V(g->v[best]);
    s->events[DECA_EV_CLOSING_CORNER]++;
}

/* `speed` of entry e's command (unit turn ua at angle a) lowered by the goal turn where e's
 * transition is bound for the goal (executor._goal_turned) */
static double goal_turned(const deca_state *s, const deca_entry *e, double speed, double ua,
                          double a)
{
    double turned;
    if (!DECA_HAS_TOLERANCE || !marking_equal(&e->target, &DECA_GOAL)) return speed;
    turned = goal_turn_cap(speed, ua, s->lead, fabs(a - DECA_GOAL_POSE[2]));
    return turned < speed ? turned : speed;
}

/* the speed the rule sends entry e's command (direction u, cell cap vmax) at angle a:
 * the commanded speed, the cell's cap, the goal turn's (decide_core; ahead.py _sent_speed) */
static double sent_speed(const deca_state *s, const deca_entry *e, const double u[3],
                         double vmax, double a)
{
    return goal_turned(s, e, vmax < s->speed ? vmax : s->speed, u[2], a);
}

/* the slowest rate at which the unit command u opens the pairs of e not in t (ahead.py
 * _opening) */
static double opening(const deca_entry *e, const deca_entry *t, double c, double sn, double x,
                      double y, const double u[3])
{
    double rate = HUGE_VAL, gr[3], r;
    int i;
    FOR_PAIRS(i, &e->marking) {
        if (marking_has(&t->marking, i)) continue;
        pair_segment(i, c, sn, x, y, gr);
        r = gr[0] * u[0] + gr[1] * u[1] + gr[2] * u[2] / DECA_LEVER;
        if (r < rate) rate = r;
    }
    return rate;
}

/* a planned loss that its target's command makes (ahead.py _loss_ahead): the target's
 * entry where its grid's command at q, inside the grid, opens every pair the loss drops,
 * and faster than the entry's own command, each at the speed the rule sends it. A sparse
 * export's query off the band or not stored is counted and keeps the entry's own command
 * (the Python's answer there is the dense table's) */
static int loss_ahead(deca_state *s, int entry, double x, double y, double a)
{
    const deca_entry *e = &DECA_ENTRIES[entry], *t;
    double u[3], own[3], vmax, vown, rate, mine = 0.0, c = cos(a), sn = sin(a);
    int interpolated, clamped, band, look;
    if (e->contact == entry || DECA_ENTRIES[e->contact].grid < 0) return -1;
    t = &DECA_ENTRIES[e->contact];
    look = grid_command(&DECA_GRIDS[t->grid], x, y, a, u, &vmax, &interpolated, &clamped,
                        &band);
    count_moved(s, (band ? 1 : 0) | (look == LOOK_NOT_STORED ? 2 : 0));
    if (look != LOOK_OK || clamped || band) return -1;
    rate = opening(e, t, c, sn, x, y, u);
    if (!(rate > DECA_CLOSING_EPS)) return -1;
    look = grid_command(&DECA_GRIDS[e->grid], x, y, a, own, &vown, &interpolated, &clamped,
                        &band);
    count_moved(s, (band ? 1 : 0) | (look == LOOK_NOT_STORED ? 2 : 0));
    if (look == LOOK_NOT_STORED || band) return -1;
    if (look == LOOK_OK) mine = opening(e, t, c, sn, x, y, own) * sent_speed(s, e, own, vown, a);
    if (!(rate * sent_speed(s, t, u, vmax, a) > mine)) return -1;
    s->events[DECA_EV_LOSS_AHEAD]++;
    return e->contact;
}

/* a guarded move back onto the lost contacts of entry `lost` (regain.py _regain_toward) */
static int regain_toward(deca_state *s, int lost, const double q[3], deca_command *c)
{
    const deca_entry *e = &DECA_ENTRIES[lost];
    double u[3], p[3], cap, speed, unit[3];
    double x = q[0], y = q[1], a = q[2];
    int not_stored = 0;
    s->events[DECA_EV_REGAIN_MOVE]++;
    if (!regain_direction(&e->marking, x, y, a, u)) {
        put(s, c, 0.0, 0.0, 0.0, DECA_MODE_HOLD);
        return DECA_OK;
    }
    lead_point(s, q, p);
    unit[0] = u[0];
    unit[1] = u[1];
    unit[2] = u[2] / DECA_LEVER;
    if (e->grid >= 0 && grid_covers(&DECA_GRIDS[e->grid], x, y, a)
        && grid_covers(&DECA_GRIDS[e->grid], p[0], p[1], p[2])) {
        const deca_grid *g = &DECA_GRIDS[e->grid];
        cap = py_min(grid_cap(g, 1, x, y, a, &not_stored), grid_cap(g, 1, p[0], p[1], p[2],
                                                                    &not_stored));
        count_moved(s, not_stored);
    } else {
        cap = py_min(cap_free(q, unit, s->speed), cap_free(p, unit, s->speed));
    }
    cap = spread_cap(s, cap, q, unit);
    speed = part_brake(s, u, py_min(s->speed, cap), DECA_EV_REGAIN_BRAKE);
    put(s, c, u[0] * speed, u[1] * speed, u[2] / DECA_LEVER * speed, DECA_MODE_REGAIN_MOVE);
    return DECA_OK;
}

/* the rule in the fixture's frame (as estimated): executor._decide */
static int decide_core(deca_state *s, const deca_marking *seen, const double q[3], double t,
                       const double wrench[3], deca_command *c)
{
    deca_marking m = *seen;
    const deca_entry *e;
    int entry, mode = -1, status = DECA_OK, look, interpolated, clamped, band = 0;
    int not_stored = 0;
    double u[3], vmax, vpred = HUGE_VAL, speed, x = q[0], y = q[1], a = q[2];
    int empty = marking_empty(&m);
    s->q_now[0] = x;
    s->q_now[1] = y;
    s->q_now[2] = a;
    if (marking_subset(&DECA_GOAL, &m) || (s->seating && marking_subset(&m, &DECA_GOAL))) {
        at_goal(s, &m, q, c);
        return DECA_OK;
    }
    s->seating = 0;
    entry = policy_entry(s, &m);
    if (!empty) {
        s->touched = 1;
        s->entry_phase = ENTRY_NONE;
        if (entry < 0) {
            const deca_entry *acting = s->acting >= 0 ? &DECA_ENTRIES[s->acting] : 0;
            if (acting && acting->multi && marking_subset(&acting->span_lo, &m)
                && marking_subset(&m, &acting->span_hi)) {
                s->events[DECA_EV_IN_PROGRESS]++;
                entry = s->acting;
                mode = DECA_MODE_IN_PROGRESS;
            } else {
                int sub = stand_in(&m);
                if (sub >= 0) {
                    s->events[DECA_EV_SUBSET_STATE]++;
                    entry = sub;
                    mode = DECA_MODE_SUBSET;
                }
            }
        }
    } else if (DECA_HAS_ENTRY
               && (!s->touched || (s->last_contact >= 0
                                   && marking_empty(&DECA_ENTRIES[s->last_contact].marking)))) {
        return entry_move(s, q, c);   /* before any contact, or after the planned loss */
    } else if (s->touched && s->last_contact >= 0) {
        s->events[DECA_EV_LOST_CONTACT]++;
        if (!s->has_off_since) {
            s->has_off_since = 1;
            s->off_since = t;
        } else if (t - s->off_since > s->regain_delay
                   || (s->regain_gap != HUGE_VAL
                       && marking_gap(&DECA_ENTRIES[s->last_contact].marking, q)
                              > s->regain_gap)) {
            return regain_toward(s, s->last_contact, q, c);
        }
        entry = s->last_contact;
        mode = DECA_MODE_REGAIN;
    }
    if (!empty) s->has_off_since = 0;
    /* the marking the rule acts for: m itself, or the entry it was mapped to */
    if (entry < 0 || DECA_ENTRIES[entry].grid < 0) {
        int acting_empty = entry >= 0 ? marking_empty(&DECA_ENTRIES[entry].marking) : empty;
        if (acting_empty) return keep_going(s, t, c);
        return back_off(s, t, DECA_EV_UNKNOWN_STATE, c);
    }
    if (mode < 0 && !marking_empty(&DECA_ENTRIES[entry].marking)) {
        int ahead = loss_ahead(s, entry, x, y, a);
        if (ahead >= 0) entry = ahead;
    }
    e = &DECA_ENTRIES[entry];
    empty = marking_empty(&e->marking);
    if (!empty && mode != DECA_MODE_REGAIN) {
        s->last_contact = e->contact;
        s->acting = entry;
    }
    if (s->lead > 0.0) {
        double px = x + s->last[0] * s->lead, py = y + s->last[1] * s->lead;
        double pa = a + s->last[2] * s->lead;
        look = grid_command(&DECA_GRIDS[e->grid], x, y, a, u, &vmax, &interpolated, &clamped,
                            &band);
        if (look == LOOK_OK)
            vpred = grid_cap(&DECA_GRIDS[e->grid], 0, px, py, pa, &not_stored);
    } else {
        look = grid_command(&DECA_GRIDS[e->grid], x, y, a, u, &vmax, &interpolated, &clamped,
                            &band);
    }
    if (look == LOOK_NOT_STORED) {
        s->events[DECA_EV_NOT_STORED]++;
        return back_off(s, t, DECA_EV_NO_COMMAND, c);
    }
    if (look == LOOK_NONE) return back_off(s, t, DECA_EV_NO_COMMAND, c);
    if (!interpolated) closing_corner(s, e, &DECA_GRIDS[e->grid], x, y, a, u, &vmax);
    count_moved(s, not_stored);
    if (vpred < vmax) vmax = vpred;
    if (s->localise) {
        double dir[3];
        dir[0] = u[0];
        dir[1] = u[1];
        dir[2] = u[2] / DECA_LEVER;
        vmax = spread_cap(s, vmax, q, dir);
    }
    if (clamped) {
        if (empty && s->touched) return keep_going(s, t, c);
        s->events[DECA_EV_OUTSIDE_GRID]++;
        status = DECA_CLAMPED;
    }
    if (band) {                      /* sparse storage: onto the stored band */
        s->events[DECA_EV_OUTSIDE_BAND]++;
        status = DECA_CLAMPED;
    }
    if (!(u[0] != 0.0 || u[1] != 0.0 || u[2] != 0.0))
        return back_off(s, t, DECA_EV_NO_COMMAND, c);
    if (!interpolated) s->events[DECA_EV_NEAREST_NODE]++;
    speed = s->speed;
    if (vmax < speed) {
        speed = vmax;
        s->events[DECA_EV_SLOWED]++;
        if (empty) speed = part_brake(s, u, speed, DECA_EV_APPROACH_BRAKE);
    }
    if (mode < 0) mode = interpolated ? DECA_MODE_INTERP : DECA_MODE_NEAREST;
    if (!empty) wind_up(&e->marking, q, u, wrench);
    {
        double turned = goal_turned(s, e, speed, u[2], a);
        if (turned < speed) {
            speed = turned;
            s->events[DECA_EV_GOAL_TURN]++;
        }
    }
    put(s, c, u[0] * speed, u[1] * speed, u[2] / DECA_LEVER * speed, mode);
    c->transition = e->transition;
    return status;
}
