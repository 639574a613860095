/* Not part of an export: the test and benchmark harness linked beside it (POSIX clock).
 * deca_replay runs a stream of observations through the rule; deca_time_stream also times
 * every decision, each the fastest of `repeats` runs from the same state (the state is
 * copied before and restored between runs), less the clock's own cost. */
#define _POSIX_C_SOURCE 199309L
#include <string.h>
#include <time.h>

#include "deca_tables.h"

void deca_replay(deca_state *s, const deca_observation *obs, long n, deca_command *out,
                 int *status)
{
    long k;
    for (k = 0; k < n; ++k) status[k] = deca_decide(s, &obs[k], &out[k]);
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

double deca_clock_cost_ns(void)
{
    double best = 1e30;
    int r;
    for (r = 0; r < 2000; ++r) {
        double t0 = now_ns(), t1 = now_ns();
        if (t1 - t0 < best) best = t1 - t0;
    }
    return best;
}

void deca_time_stream(deca_state *s, const deca_observation *obs, long n, int repeats,
                      double *ns, deca_command *out, int *status)
{
    static deca_state saved;
    double cost = deca_clock_cost_ns();
    long k;
    for (k = 0; k < n; ++k) {
        double best = 1e30;
        int r;
        memcpy(&saved, s, sizeof saved);
        for (r = 0; r < repeats; ++r) {
            double t0, t1;
            memcpy(s, &saved, sizeof saved);
            t0 = now_ns();
            status[k] = deca_decide(s, &obs[k], &out[k]);
            t1 = now_ns();
            if (t1 - t0 < best) best = t1 - t0;
        }
        ns[k] = best > cost ? best - cost : 0.0;
    }
}
