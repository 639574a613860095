/* Sanitizer driver (tests/test_export_c.py): reads deca_observation records (the ABI of
 * this compiler, written by ctypes) from the file argv[1] and decides each, twice over
 * with two configurations; exits 1 if a status is unknown, a command not finite, or a
 * command faster than the commanded speed. Built with -fsanitize=address,undefined:
 * any read outside an array or undefined behaviour aborts the run. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "deca_tables.h"

static deca_state state;

static int check(const deca_command *c, int status, double speed, double lever)
{
    double v;
    if (status < DECA_OK || status > DECA_BAD_INPUT) return 0;
    if (!isfinite(c->qdot[0]) || !isfinite(c->qdot[1]) || !isfinite(c->qdot[2])) return 0;
    v = sqrt(c->qdot[0] * c->qdot[0] + c->qdot[1] * c->qdot[1]
             + c->qdot[2] * lever * c->qdot[2] * lever);
    if (v > speed * (1.0 + 1e-6)) return 0;   /* a node's float32 unit vector: |u| = 1 +- 6e-8 */
    if (c->mode < 0 || c->mode >= DECA_N_MODES || !deca_mode_name(c->mode)) return 0;
    if (c->transition >= DECA_N_TRANSITIONS) return 0;
    return 1;
}

int main(int argc, char **argv)
{
    static const double speeds[2] = {370.0, 1500.0};
    deca_observation *obs;
    long n, k;
    int pass, counts[4] = {0, 0, 0, 0};
    FILE *f;
    double lever = argc > 2 ? atof(argv[2]) : 1.0;
    if (argc < 2 || !(f = fopen(argv[1], "rb"))) return 2;
    fseek(f, 0, SEEK_END);
    n = ftell(f) / (long)sizeof *obs;
    fseek(f, 0, SEEK_SET);
    obs = malloc((size_t)(n > 0 ? n : 1) * sizeof *obs);
    if (!obs || fread(obs, sizeof *obs, (size_t)n, f) != (size_t)n) return 2;
    fclose(f);
    for (pass = 0; pass < 2; ++pass) {
        deca_config cfg = {speeds[pass], 0.0035 * pass, 0.02, 0.05, DECA_TASK_BOX};
        if (pass == 0) cfg.box[0] = cfg.box[1] = cfg.box[2] = 0.0;
        if (deca_init(&state, &cfg) != DECA_OK) return 3;
        for (k = 0; k < n; ++k) {
            deca_command c;
            int status = deca_decide(&state, &obs[k], &c);
            if (!check(&c, status, cfg.speed, lever)) {
                fprintf(stderr, "observation %ld: status %d, command (%g, %g, %g) mode %d\n",
                        k, status, c.qdot[0], c.qdot[1], c.qdot[2], c.mode);
                return 1;
            }
            counts[status]++;
        }
    }
    printf("%d %d %d %d\n", counts[0], counts[1], counts[2], counts[3]);
    free(obs);
    return 0;
}
