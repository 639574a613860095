/* A minimal control loop around the exported rule: read an observation, decide, write the
 * command. Here the observations come from stdin, one per line:
 *     t x y alpha fx fy m pair,pair,...      (s, mm, mm, rad, N, N, N mm; "-" no contact)
 * and each command goes to stdout as "status mode transition xdot ydot alphadot". On a
 * robot controller the loop body runs once per servo cycle: the contact state from its
 * monitor, q from the kinematics, the wrench from the wrist sensor.
 *
 *     ./example 150 0.0035 < observations.txt     (speed mm/s, the loop's lead s)
 * The calibration box is the task's (DECA_TASK_BOX): the estimator corrects the fixture's
 * pose from the contact events within it.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "deca_tables.h"

static int parse_marking(char *text, deca_marking *m)
{
    char *name;
    memset(m, 0, sizeof *m);
    if (strcmp(text, "-") == 0) return 0;
    for (name = strtok(text, ","); name; name = strtok(NULL, ",")) {
        int i = deca_pair_index(name);
        if (i < 0) return -1;
        m->bits[i >> 5] |= 1u << (i & 31);
    }
    return 0;
}

int main(int argc, char **argv)
{
    static deca_state state;            /* ~10 KB: static, not on a small stack */
    deca_config cfg = {150.0, 0.0035, 0.02, 0.05, DECA_TASK_BOX};
    deca_observation o;
    deca_command c;
    char line[4096], pairs[4000];
    if (argc > 1) cfg.speed = atof(argv[1]);
    if (argc > 2) cfg.lead = atof(argv[2]);
    if (deca_init(&state, &cfg) != DECA_OK) {
        fprintf(stderr, "deca_init: bad configuration\n");
        return 2;
    }
    while (fgets(line, sizeof line, stdin)) {
        int status;
        if (sscanf(line, "%lf %lf %lf %lf %lf %lf %lf %3999s", &o.t, &o.q[0], &o.q[1],
                   &o.q[2], &o.wrench[0], &o.wrench[1], &o.wrench[2], pairs) != 8
            || parse_marking(pairs, &o.marking) != 0) {
            fprintf(stderr, "skipped: %s", line);
            continue;
        }
        status = deca_decide(&state, &o, &c);
        printf("%d %s %s %.17g %.17g %.17g\n", status, deca_mode_name(c.mode),
               c.transition >= 0 ? deca_transition_name(c.transition) : "-", c.qdot[0],
               c.qdot[1], c.qdot[2]);
    }
    return 0;
}
