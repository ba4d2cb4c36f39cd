/*
 * describe.c: print the variable table for `manip build`, which renders it
 * as modelDescription.xml (FMI 2 or 3). One line per variable, tab-separated:
 *   vr  name  type  causality  variability  unit  start  description  declaredType  min  max
 */
#include "instance.h"

#include "c_locale.h"

#include <stdio.h>

static const char *type_name[] = {"Real", "Integer", "Boolean", "Enumeration"};
static const char *caus_name[] = {"parameter", "input", "output", "independent", "local"};
static const char *var_name[] = {"fixed", "continuous", "discrete", "constant"};

static void collect(void *env, int status, const char *cat, const char *msg)
{
    (void)status; (void)cat;
    FILE *err = env;
    fprintf(err, "%s\n", msg);
}

/* Returns 0 on success; on failure the reason is written to `err_path`'s stream (stderr if NULL). */
__attribute__((visibility("default"))) int manip_fmu_describe(const char *resource_dir, const char *out_path)
{
    fmu_instance *fi = fmu_instantiate("describe", NULL, resource_dir, collect, stderr, 1);
    if (!fi) return 1;
    FILE *f = fopen(out_path, "w");
    if (!f) { fmu_free(fi); return 2; }
    fprintf(f, "n\t%d\n", fi->n);
    for (int k = 0; k < fi->nvars; ++k) {
        const fmu_var *x = &fi->vars[k];
        const double start = x->real ? *x->real : (double)*x->integer;
        char start_text[40], min_text[40], max_text[40]; /* %.17g round-trips a double; the C locale's
                                                          * point, whatever the host set; inf where unbounded */
        manip_snprintf_c(start_text, sizeof start_text, "%.17g", start);
        manip_snprintf_c(min_text, sizeof min_text, "%.17g", x->min);
        manip_snprintf_c(max_text, sizeof max_text, "%.17g", x->max);
        fprintf(f, "%d\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n", k, x->name, type_name[x->type],
                caus_name[x->causality], var_name[x->variability], x->unit ? x->unit : "", start_text,
                x->description, x->declared ? x->declared : "", min_text, max_text);
    }
    fclose(f);
    /* validate the start values as ExitInitializationMode would */
    int bad = manip_finalize(fi->model);
    if (bad) fprintf(stderr, "invalid parameter: %s\n", manip_error(fi->model));
    else if (!fi->controller && fmu_check_start_in_range(fi)) bad = 4; /* the reason went to the logger */
    fmu_free(fi);
    return bad ? 3 : 0;
}

/* Solver statistics for drivers and benchmarks, FMU_NSTATS counters in the order of
 * config.h's FMU_STAT_* (steps, RHS calls, root-function calls, friction events, ..., stop events). */
__attribute__((visibility("default"))) void manip_fmu_statistics(void *instance, long out[FMU_NSTATS])
{
    const fmu_instance *fi = instance;
    fmu_integrator_stats(fi, out);
    out[FMU_STAT_EVENTS] = fi->friction_events;
    out[FMU_STAT_LIMIT_EVENTS] = fi->limit_events;
}
