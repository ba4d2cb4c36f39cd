/*
 * instance.c: life cycle, state machine, variable access and saved states
 * of one FMU instance (FMI-version independent).
 */
#include "instance.h"

#include "c_locale.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- logging ---------------------------------------------------------------- */

static const char *category_name(unsigned c)
{
    switch (c) {
    case LOG_EVENTS: return "logEvents";
    case LOG_STATUS_WARNING: return "logStatusWarning";
    case LOG_STATUS_DISCARD: return "logStatusDiscard";
    case LOG_STATUS_ERROR: return "logStatusError";
    case LOG_SOLVER: return "logSolver";
    default: return "logCalls";
    }
}

/* Debug messages need logging on and their category enabled. A message that explains a
 * Discard, Error or Fatal status always reaches the importer (as in the FMI SDK's templates):
 * importers often instantiate with loggingOn = false, and an error must not be silent. */
void fmu_log(fmu_instance *fi, int status, unsigned category, const char *fmt, ...)
{
    if (!fi || !fi->log || (status < FMU_DISCARD && !(fi->log_mask & category))) return;
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    manip_vsnprintf_c(msg, sizeof msg, fmt, ap); /* numbers in the C locale, whatever the host set */
    va_end(ap);
    fi->log(fi->log_env, status, category_name(category), msg);
}

void fmu_set_logging(fmu_instance *fi, int on, size_t ncat, const char *const cats[])
{
    if (!on) { fi->log_mask = 0; return; }
    if (ncat == 0 || !cats) { fi->log_mask = LOG_ALL; return; }
    fi->log_mask = 0;
    static const unsigned all[] = {LOG_EVENTS, LOG_STATUS_WARNING, LOG_STATUS_DISCARD, LOG_STATUS_ERROR, LOG_SOLVER,
                                   LOG_CALLS};
    for (size_t k = 0; k < ncat; ++k)
        for (size_t j = 0; j < sizeof all / sizeof all[0]; ++j)
            if (cats[k] && strcmp(cats[k], category_name(all[j])) == 0) fi->log_mask |= all[j];
}

const char *fmu_state_name(fmu_state s)
{
    static const char *names[] = {"Instantiated", "Initialization Mode", "Step Mode", "Step Discarded",
                                  "Terminated", "Error", "Event Mode", "Continuous-Time Mode"};
    return names[s];
}

/* ---- the robot file ------------------------------------------------------- */

static int read_robot(fmu_instance *fi, FILE *f, const char *path)
{
    char line[512], key[128], a[64], b[64];
    int n = 0;
    if (!fgets(line, sizeof line, f) || strncmp(line, FMU_ROBOT_MAGIC, strlen(FMU_ROBOT_MAGIC)) != 0) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: not a robot file (first line must be '%s')", path,
                FMU_ROBOT_MAGIC);
        return -1;
    }
    if (!fgets(line, sizeof line, f) || sscanf(line, "n %d", &n) != 1) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: second line must be 'n <joints>'", path);
        return -1;
    }
    char msg[MANIP_MSG_LEN];
    fi->model = manip_create(n, msg, sizeof msg);
    if (!fi->model) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: %s", path, msg);
        return -1;
    }
    fi->n = n;
    for (int i = 0; i < n; ++i) {
        int k;
        if (!fgets(line, sizeof line, f) || sscanf(line, "joint %d %63s %63s", &k, a, b) != 3 || k != i + 1) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: expected 'joint %d <revolute|prismatic> <dh|mdh|urdf>'",
                    path, i + 1);
            return -1;
        }
        manip_joint *J = &fi->model->joint[i];
        J->type = strcmp(a, "prismatic") == 0 ? MANIP_PRISMATIC : MANIP_REVOLUTE;
        J->frame = strcmp(b, "dh") == 0 ? MANIP_DH : (strcmp(b, "urdf") == 0 ? MANIP_URDF : MANIP_MDH);
        if ((strcmp(a, "revolute") && strcmp(a, "prismatic")) || (strcmp(b, "dh") && strcmp(b, "mdh") && strcmp(b, "urdf"))) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: joint %d: unknown type %s or frame %s", path, k, a, b);
            return -1;
        }
    }
    /* "controller <law>" after the joints: a controller FMU of this robot (controller.c) */
    int pending = 0; /* line holds the first value line already */
    if (fgets(line, sizeof line, f)) {
        if (strncmp(line, "controller ", 11) == 0) {
            if (sscanf(line, "controller %63s", a) != 1 ||
                !(fi->controller = strcmp(a, "gravity") == 0 ? FMU_CONTROL_GRAVITY
                                   : strcmp(a, "pd") == 0    ? FMU_CONTROL_PD
                                   : strcmp(a, "ct") == 0    ? FMU_CONTROL_CT
                                                             : FMU_ARM)) {
                fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s:%d: unknown controller '%s' (gravity, pd or ct)", path,
                        3 + n, line + 11);
                return -1;
            }
        } else {
            pending = 1;
        }
    }
    /* storage, then the table, then the values by name */
    size_t nn = (size_t)n;
    fi->q0 = calloc(nn, sizeof(double)); fi->qd0 = calloc(nn, sizeof(double));
    fi->tau = calloc(nn, sizeof(double)); fi->q = calloc(nn, sizeof(double));
    fi->qd = calloc(nn, sizeof(double)); fi->qdd = calloc(nn, sizeof(double));
    fi->tau_f = calloc(nn, sizeof(double)); fi->dir = calloc(nn, sizeof(double));
    fi->stuck = calloc(nn, sizeof(int)); fi->scratch = calloc(10 * nn + 16, sizeof(double));
    fi->starting = calloc(nn, sizeof(int)); fi->dtau = calloc(nn, sizeof(double));
    fi->at_limit = calloc(nn, sizeof(int)); fi->tau_limit = calloc(nn, sizeof(double));
    fi->z = calloc(2 * nn, sizeof(double));
    if (!fi->q0 || !fi->qd0 || !fi->tau || !fi->q || !fi->qd || !fi->qdd || !fi->tau_f || !fi->dir || !fi->stuck ||
        !fi->starting || !fi->dtau || !fi->at_limit || !fi->tau_limit || !fi->z ||
        !fi->scratch ||
        (fi->controller ? fmu_controller_create(fi) || fmu_controller_variables(fi) : fmu_build_variables(fi))) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "out of memory building a %d-joint instance", n);
        return -1;
    }
    int lineno = 2 + n + !pending;
    while (pending || fgets(line, sizeof line, f)) {
        pending = 0;
        ++lineno;
        char val[128];
        if (line[0] == '#' || line[0] == '\n') continue;
        if (sscanf(line, "%127s %127s", key, val) != 2) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s:%d: expected '<variable> <value>'", path, lineno);
            return -1;
        }
        const int k = fmu_find_by_name(fi, key);
        if (k < 0 || fi->vars[k].causality != CA_PARAMETER) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s:%d: '%s' is not a parameter of this FMU", path, lineno, key);
            return -1;
        }
        char *end;
        const double v = manip_strtod_c(val, &end); /* "0.5" under a decimal-comma host locale too */
        if (*end || end == val) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s:%d: value '%s' of %s is not a number", path, lineno, val, key);
            return -1;
        }
        const fmu_var *x = &fi->vars[k]; /* the file is untrusted (an FMU can be edited): checked as fmi2SetReal */
        if (isnan(v) || (isinf(v) && !x->infinite_ok) || v < x->min || v > x->max ||
            (x->integer && (fabs(v) > 2147483647.0 || v != (double)(int)v))) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s:%d: %s = %s: must be a finite %s in [%g, %g]", path, lineno,
                    key, val, x->integer ? "integer" : "number", x->min, x->max);
            return -1;
        }
        if (x->real) *x->real = v;
        else *x->integer = (int)v;
    }
    return 0;
}

/* Snapshot of every variable's value at instantiation, for fmu_reset. */
static double *snapshot(const fmu_instance *fi)
{
    double *s = malloc((size_t)fi->nvars * sizeof *s);
    if (s)
        for (int k = 0; k < fi->nvars; ++k) s[k] = fi->vars[k].real ? *fi->vars[k].real : *fi->vars[k].integer;
    return s;
}

/* FNV-1a, 32 bits */
static unsigned fnv1a(const char *text)
{
    unsigned h = 2166136261u;
    for (const unsigned char *p = (const unsigned char *)(text ? text : ""); *p; ++p) h = (h ^ *p) * 16777619u;
    return h;
}

fmu_instance *fmu_instantiate(const char *name, const char *token, const char *resource_dir, fmu_logger log, void *env,
                              int logging_on)
{
    fmu_instance *fi = calloc(1, sizeof *fi);
    if (!fi) return NULL;
    fi->token_hash = fnv1a(token);
    fi->log = log;
    fi->log_env = env;
    fi->log_mask = logging_on ? (LOG_ALL & ~LOG_CALLS) : 0; /* every FMI call only on request */
    fi->name = malloc(strlen(name ? name : "") + 1);
    if (!fi->name) { free(fi); return NULL; }
    strcpy(fi->name, name ? name : "");
    fi->tolerance = FMU_DEFAULT_TOLERANCE;
    fi->friction_model = fi->friction_model_enum = FMU_FRICTION_STICK_SLIP;
    /* Adams-Moulton by default: the arm is not stiff between events, and at the same tolerance Adams
     * takes 0.86x BDF's steps on the open-loop Panda, as accurately (docs/fmu.md); bdf for stiff setups. */
    fi->integrator_kind = fi->integrator_enum = FMU_INTEGRATOR_ADAMS;
    fi->friction_model_code = fi->integrator_code = -1;
    fi->quat_tool[0] = 1.0;

    char path[4096];
    if (!resource_dir) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "no resource location given: cannot read %s", FMU_ROBOT_FILE);
        fmu_free(fi);
        return NULL;
    }
    snprintf(path, sizeof path, "%s/%s", resource_dir, FMU_ROBOT_FILE);
    FILE *f = fopen(path, "r");
    if (!f) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "cannot open the robot description %s", path);
        fmu_free(fi);
        return NULL;
    }
    const int rc = read_robot(fi, f, path);
    fclose(f);
    if (!rc) fmu_apply_codes(fi);
    if (rc || !(fi->start = snapshot(fi))) {
        fmu_free(fi);
        return NULL;
    }
    for (int k = 0; k < fi->nvars; ++k) fi->nparams += fi->vars[k].causality == CA_PARAMETER;
    fi->fmi_version = 2;
    fi->state = ST_INSTANTIATED;
    return fi;
}

void fmu_free(fmu_instance *fi)
{
    if (!fi) return;
    fmu_integrator_free(fi);
    manip_free(fi->model);
    free(fi->q0); free(fi->qd0); free(fi->tau); free(fi->q); free(fi->qd); free(fi->qdd);
    free(fi->tau_f); free(fi->dir); free(fi->stuck); free(fi->scratch); free(fi->starting); free(fi->dtau);
    free(fi->at_limit); free(fi->tau_limit); free(fi->z);
    fmu_controller_free(fi);
    free(fi->vars);
    free(fi->start);
    free(fi->name);
    free(fi);
}

/* ---- life cycle ---------------------------------------------------------- */

fmu_status fmu_enter_initialization(fmu_instance *fi, int tolerance_defined, double tolerance, double start_time)
{
    if (tolerance_defined) {
        if (!(tolerance > 0.0) || !isfinite(tolerance)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "tolerance = %g: must be a finite number > 0", tolerance);
            return FMU_ERROR;
        }
        fi->tolerance = tolerance;
    }
    if (!isfinite(start_time)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "startTime is not finite");
        return FMU_ERROR;
    }
    fi->time = start_time;
    fi->state = ST_INITIALIZATION;
    fi->outputs_valid = 0;
    return FMU_OK;
}

int fmu_check_start_in_range(fmu_instance *fi)
{
    for (int i = 0; i < fi->n; ++i) {
        const manip_joint *J = &fi->model->joint[i];
        if (fi->q0[i] >= J->lower && fi->q0[i] <= J->upper) continue;
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "invalid parameter: q0[%d] = %g is outside [joint[%d].lower, "
                "joint[%d].upper] = [%g, %g]", i + 1, fi->q0[i], i + 1, i + 1, J->lower, J->upper);
        return -1;
    }
    return 0;
}

fmu_status fmu_exit_initialization(fmu_instance *fi)
{
    if (manip_finalize(fi->model)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "invalid parameter: %s", manip_error(fi->model));
        return FMU_ERROR;
    }
    if (fi->controller) { /* an algebraic law: nothing to integrate */
        fi->outputs_valid = 0;
        fi->state = ST_STEP;
        return FMU_OK;
    }
    if (fmu_check_start_in_range(fi)) return FMU_ERROR;
    memcpy(fi->q, fi->q0, (size_t)fi->n * sizeof(double));
    memcpy(fi->qd, fi->qd0, (size_t)fi->n * sizeof(double));
    memset(fi->stuck, 0, (size_t)fi->n * sizeof(int));
    memset(fi->starting, 0, (size_t)fi->n * sizeof(int));
    memset(fi->dir, 0, (size_t)fi->n * sizeof(double));
    memset(fi->at_limit, 0, (size_t)fi->n * sizeof(int));
    fmu_clear_input_derivatives(fi);
    fi->friction_events = 0;
    fi->limit_events = 0;
    if (fmu_initial_modes(fi)) return FMU_ERROR;
    fi->outputs_valid = 0;
    if (fi->model_exchange) { /* the importer integrates: no CVODE; Event Mode follows initialization */
        fi->state = ST_EVENT;
        return FMU_OK;
    }
    if (fmu_integrator_create(fi)) return FMU_ERROR;
    fi->state = ST_STEP;
    return FMU_OK;
}

fmu_status fmu_do_step(fmu_instance *fi, double t, double h, double *last_time)
{
    if (last_time) *last_time = fi->time;
    if (!isfinite(t) || !isfinite(h) || h < 0.0) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "DoStep: invalid communication point %g or step size %g", t, h);
        return FMU_ERROR;
    }
    if (fabs(t - fi->time) > 1e-9 * (1.0 + fabs(fi->time))) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR,
                "DoStep: currentCommunicationPoint %.17g differs from the FMU's time %.17g", t, fi->time);
        return FMU_ERROR;
    }
    if (h == 0.0) return FMU_OK;
    if (fi->controller) { /* the law has no state: its output at t + h follows the inputs set there */
        fi->time = t + h;
        fi->outputs_valid = 0;
        if (last_time) *last_time = fi->time;
        return FMU_OK;
    }
    const fmu_status st = fmu_integrate(fi, t + h, last_time);
    fi->outputs_valid = 0;
    if (st <= FMU_WARNING) fmu_clear_input_derivatives(fi); /* they were for this step */
    if (st == FMU_DISCARD) fi->state = ST_STEP_DISCARDED;    /* at last_time: doStep again is refused */
    return st;
}

fmu_status fmu_terminate(fmu_instance *fi)
{
    fi->state = ST_TERMINATED;
    return FMU_OK;
}

void fmu_apply_codes(fmu_instance *fi)
{
    fi->friction_model = fi->friction_model_code >= 0 ? fi->friction_model_code : fi->friction_model_enum;
    fi->integrator_kind = fi->integrator_code >= 0 ? fi->integrator_code : fi->integrator_enum;
}

fmu_status fmu_reset(fmu_instance *fi)
{
    const double *s = fi->start;
    for (int k = 0; k < fi->nvars; ++k) {
        if (fi->vars[k].real) *fi->vars[k].real = s[k];
        else *fi->vars[k].integer = (int)s[k];
    }
    fmu_apply_codes(fi);
    fi->model->finalized = 0;
    fi->tolerance = FMU_DEFAULT_TOLERANCE;
    fi->time = 0.0;
    fi->outputs_valid = 0;
    fmu_integrator_free(fi);
    fi->state = ST_INSTANTIATED;
    return FMU_OK;
}

/* ---- variable access ------------------------------------------------------ */

static int can_set(fmu_instance *fi, const fmu_var *x)
{
    switch (x->causality) {
    case CA_INPUT:
        return fi->state == ST_INSTANTIATED || fi->state == ST_INITIALIZATION || fi->state == ST_STEP ||
               fi->state == ST_EVENT || fi->state == ST_CONTINUOUS;
    case CA_PARAMETER: return fi->state == ST_INSTANTIATED || fi->state == ST_INITIALIZATION;
    default: return 0;
    }
}

static fmu_status refuse_set(fmu_instance *fi, const fmu_var *x)
{
    if (x->causality == CA_PARAMETER)
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s is a fixed parameter: it can be set only before initialization "
                "ends (state is %s)", x->name, fmu_state_name(fi->state));
    else
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s is an %s and cannot be set (state %s)", x->name,
                x->causality == CA_OUTPUT ? "output" : "independent variable", fmu_state_name(fi->state));
    return FMU_ERROR;
}

static fmu_status bad_vr(fmu_instance *fi, unsigned vr, const char *what)
{
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "value reference %u is not a %s variable of this FMU", vr, what);
    return FMU_ERROR;
}

fmu_status fmu_get_real(fmu_instance *fi, const unsigned *vr, size_t nvr, double *v)
{
    if (!fmu_arrays_given(fi, "GetReal", nvr, vr, v)) return FMU_ERROR;
    unsigned need = 0;
    for (size_t k = 0; k < nvr; ++k) {
        const fmu_var *x = fmu_lookup(fi, vr[k]);
        if (!x || x->type != VT_REAL) return bad_vr(fi, vr[k], "Real/Float64");
        need |= 1u << x->group;
    }
    if (fmu_update_outputs(fi, need)) return FMU_ERROR;
    for (size_t k = 0; k < nvr; ++k) v[k] = *fi->vars[vr[k]].real;
    return FMU_OK;
}

fmu_status fmu_set_real(fmu_instance *fi, const unsigned *vr, size_t nvr, const double *v)
{
    if (!fmu_arrays_given(fi, "SetReal", nvr, vr, v)) return FMU_ERROR;
    for (size_t k = 0; k < nvr; ++k) {
        fmu_var *x = fmu_lookup(fi, vr[k]);
        if (!x || x->type != VT_REAL) return bad_vr(fi, vr[k], "Real/Float64");
        if (!can_set(fi, x)) return refuse_set(fi, x);
        if (isnan(v[k]) || (isinf(v[k]) && !x->infinite_ok)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s = %g refused: the value must be %s", x->name, v[k],
                    x->infinite_ok ? "a number (+-inf: none)" : "finite");
            return FMU_ERROR;
        }
        if (v[k] < x->min || v[k] > x->max) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s = %g is outside [%g, %g]", x->name, v[k], x->min, x->max);
            return FMU_ERROR;
        }
        *x->real = v[k];
        if (x->causality == CA_PARAMETER) fi->model->finalized = 0;
        fi->outputs_valid = 0;
    }
    return FMU_OK;
}

void fmu_clear_input_derivatives(fmu_instance *fi)
{
    memset(fi->dtau, 0, (size_t)fi->n * sizeof(double));
    memset(fi->df_ext, 0, sizeof fi->df_ext);
    memset(fi->dn_ext, 0, sizeof fi->dn_ext);
}

/* The derivative slot of an input variable: inputs live in tau, f_ext and n_ext. */
static double *derivative_of(fmu_instance *fi, const fmu_var *x)
{
    if (x->real >= fi->tau && x->real < fi->tau + fi->n) return fi->dtau + (x->real - fi->tau);
    if (x->real >= fi->f_ext && x->real < fi->f_ext + 3) return fi->df_ext + (x->real - fi->f_ext);
    if (x->real >= fi->n_ext && x->real < fi->n_ext + 3) return fi->dn_ext + (x->real - fi->n_ext);
    return NULL;
}

fmu_status fmu_set_input_derivatives(fmu_instance *fi, const unsigned *vr, size_t nvr, const int *order,
                                     const double *v)
{
    if (!fmu_arrays_given(fi, "SetRealInputDerivatives", nvr, vr, v) ||
        !fmu_arrays_given(fi, "SetRealInputDerivatives", nvr, order, v))
        return FMU_ERROR;
    int higher = 0;
    for (size_t k = 0; k < nvr; ++k) { /* check all first: a refused call changes nothing */
        const fmu_var *x = fmu_lookup(fi, vr[k]);
        if (!x || x->type != VT_REAL || x->causality != CA_INPUT || !derivative_of(fi, x)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetRealInputDerivatives: value reference %u is not a Real input",
                    vr[k]);
            return FMU_ERROR;
        }
        if (order[k] < 1) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetRealInputDerivatives: order %d of %s must be >= 1", order[k],
                    x->name);
            return FMU_ERROR;
        }
        if (!isfinite(v[k])) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "derivative %d of %s = %g refused: the value must be finite",
                    order[k], x->name, v[k]);
            return FMU_ERROR;
        }
    }
    for (size_t k = 0; k < nvr; ++k) {
        if (order[k] > 1) { ++higher; continue; }
        *derivative_of(fi, fmu_lookup(fi, vr[k])) = v[k];
    }
    if (higher) {
        fmu_log(fi, FMU_WARNING, LOG_STATUS_WARNING, "SetRealInputDerivatives: %d derivative(s) of order > 1 ignored: "
                "inputs are extrapolated linearly", higher);
        return FMU_WARNING;
    }
    return FMU_OK;
}

fmu_status fmu_get_int(fmu_instance *fi, const unsigned *vr, size_t nvr, long long *v, var_type want)
{
    if (!fmu_arrays_given(fi, "GetInteger", nvr, vr, v)) return FMU_ERROR;
    unsigned need = 0;
    for (size_t k = 0; k < nvr; ++k) {
        const fmu_var *x = fmu_lookup(fi, vr[k]);
        if (!x || x->type != want) return bad_vr(fi, vr[k], want == VT_BOOL ? "Boolean" : "Integer/Enumeration");
        need |= 1u << x->group;
    }
    if (fmu_update_outputs(fi, need)) return FMU_ERROR;
    for (size_t k = 0; k < nvr; ++k) v[k] = *fi->vars[vr[k]].integer;
    return FMU_OK;
}

fmu_status fmu_set_int(fmu_instance *fi, const unsigned *vr, size_t nvr, const long long *v, var_type want)
{
    if (!fmu_arrays_given(fi, "SetInteger", nvr, vr, v)) return FMU_ERROR;
    for (size_t k = 0; k < nvr; ++k) {
        fmu_var *x = fmu_lookup(fi, vr[k]);
        if (!x || x->type != want) return bad_vr(fi, vr[k], want == VT_BOOL ? "Boolean" : "Integer/Enumeration");
        if (!can_set(fi, x)) return refuse_set(fi, x);
        if ((double)v[k] < x->min || (double)v[k] > x->max) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s = %lld is outside [%g, %g]", x->name, v[k], x->min, x->max);
            return FMU_ERROR;
        }
        *x->integer = (int)v[k];
        fmu_apply_codes(fi);
        fi->model->finalized = 0;
        fi->outputs_valid = 0;
    }
    return FMU_OK;
}

/* ---- saved states ------------------------------------------------------- */

#define STATE_MAGIC 0x4d4e5033u /* "MNP3": an in-memory state */

/* Everything needed to continue bitwise, parameters included: a state restored after a reset, or in
 * another instance of this FMU, continues with the parameters it was saved with. */
struct fmu_saved {
    unsigned magic;
    int n, nparams, state, friction_events;
    double time;
    double data[]; /* q, qd, dir, tau (n each), f_ext, n_ext (3 each), stuck, starting (n each, as doubles),
                    * dtau (n), df_ext, dn_ext (3 each), at_limit (n), limit_events (1), then every parameter in
                    * variable order */
};

enum { SAVED_FIXED = 13 }; /* f_ext, n_ext, df_ext, dn_ext, limit_events */
static size_t saved_doubles(const fmu_instance *fi) { return (size_t)8 * (size_t)fi->n + SAVED_FIXED + (size_t)fi->nparams; }
static size_t saved_size(const fmu_instance *fi) { return sizeof(fmu_saved) + saved_doubles(fi) * sizeof(double); }
static double *saved_params(const fmu_instance *fi, fmu_saved *s) { return s->data + 8 * (size_t)fi->n + SAVED_FIXED; }

static int is_saved_state(const fmu_instance *fi, const fmu_saved *s)
{
    return s && s->magic == STATE_MAGIC && s->n == fi->n && s->nparams == fi->nparams;
}

/* A serialized state: a 32-byte header of little-endian-as-stored 32-bit words, then time and the data:
 *   "MNPS" magic, format version, n, state, friction events, token hash, CRC-32 of every other byte,
 *   number of parameters.
 * Importers keep states on disk and send them between processes: every field is checked before use. */
#define SERIAL_MAGIC 0x53504e4du /* "MNPS" */
#define SERIAL_VERSION 3u        /* 2: the parameters are part of the state; 3: the stops' modes */
enum { SERIAL_HEADER = 8 * 4, SERIAL_CRC_AT = 6 * 4 };

size_t fmu_state_size(const fmu_instance *fi) { return SERIAL_HEADER + (1 + saved_doubles(fi)) * sizeof(double); }

/* CRC-32 (IEEE 802.3, reflected), bitwise: states are a few kilobytes */
static unsigned crc32_of(const unsigned char *p, size_t len, unsigned crc)
{
    crc = ~crc;
    for (size_t k = 0; k < len; ++k) {
        crc ^= p[k];
        for (int b = 0; b < 8; ++b) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static unsigned state_crc(const unsigned char *buf, size_t size)
{
    const unsigned zero = 0;
    unsigned crc = crc32_of(buf, SERIAL_CRC_AT, 0);
    crc = crc32_of((const unsigned char *)&zero, sizeof zero, crc);
    return crc32_of(buf + SERIAL_CRC_AT + 4, size - SERIAL_CRC_AT - 4, crc);
}

/* A state's contents, checked before they touch the instance: NULL if valid, else what is wrong. */
static const char *invalid_state(const fmu_instance *fi, fmu_saved *s)
{
    static const char *what[] = {"time, q or qd is not finite", "an input or input derivative is not finite",
                                 "a friction mode flag is out of range", "the FMI state is out of range",
                                 "the friction event count is negative", "a parameter is out of its range",
                                 "a stop's mode is out of range", "the limit event count is not a count",
                                 "a Co-Simulation state (Step Mode) cannot be set in a Model Exchange instance",
                                 "a Model Exchange state (Event or Continuous-Time Mode) cannot be set in a "
                                 "Co-Simulation instance"};
    const size_t n = (size_t)fi->n;
    const double *d = s->data;
    const int cs_only = s->state == ST_STEP || s->state == ST_STEP_DISCARDED;
    const int me_only = s->state == ST_EVENT || s->state == ST_CONTINUOUS;
    if (!(s->state == ST_INSTANTIATED || s->state == ST_INITIALIZATION || s->state == ST_TERMINATED || cs_only ||
          me_only))
        return what[3];
    if (cs_only && fi->model_exchange) return what[8];
    if (me_only && !fi->model_exchange) return what[9];
    if (s->friction_events < 0) return what[4];
    if (!isfinite(s->time)) return what[0];
    for (size_t k = 0; k < 2 * n; ++k)
        if (!isfinite(d[k])) return what[0];
    for (size_t k = 0; k < n; ++k)
        if (d[2 * n + k] != -1.0 && d[2 * n + k] != 0.0 && d[2 * n + k] != 1.0) return what[2];
    for (size_t k = 3 * n; k < 4 * n + 6; ++k)
        if (!isfinite(d[k])) return what[1];
    for (size_t k = 4 * n + 6; k < 6 * n + 6; ++k)
        if (d[k] != 0.0 && d[k] != 1.0) return what[2];
    for (size_t k = 6 * n + 6; k < 7 * n + 12; ++k)
        if (!isfinite(d[k])) return what[1];
    for (size_t k = 7 * n + 12; k < 8 * n + 12; ++k)
        if (d[k] != -1.0 && d[k] != 0.0 && d[k] != 1.0) return what[6];
    if (!(d[8 * n + 12] >= 0.0 && d[8 * n + 12] <= 2147483647.0) || d[8 * n + 12] != floor(d[8 * n + 12]))
        return what[7];
    const double *p = saved_params(fi, s);
    for (int k = 0, j = 0; k < fi->nvars; ++k) {
        const fmu_var *x = &fi->vars[k];
        if (x->causality != CA_PARAMETER) continue;
        const double v = p[j++];
        if (isnan(v) || (isinf(v) && !x->infinite_ok) || v < x->min || v > x->max ||
            (x->integer && v != (double)(int)v))
            return what[5];
    }
    return NULL;
}

static fmu_status no_states(fmu_instance *fi, const char *fn)
{
    fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "%s: the %s controller FMU has no FMU state "
            "(canGetAndSetFMUState is false: its law is algebraic)", fn, fmu_controller_name(fi->controller));
    return FMU_ERROR;
}

fmu_status fmu_get_state(fmu_instance *fi, fmu_saved **out)
{
    if (fi->controller) return no_states(fi, "GetFMUState");
    if (!out) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "GetFMUState: FMUState is NULL");
        return FMU_ERROR;
    }
    if (*out && !is_saved_state(fi, *out)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "GetFMUState: *FMUState is not a state of this FMU");
        return FMU_ERROR;
    }
    fmu_saved *s = *out ? *out : malloc(saved_size(fi));
    if (!s) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "out of memory saving the FMU state");
        return FMU_ERROR;
    }
    const size_t n = (size_t)fi->n;
    s->magic = STATE_MAGIC;
    s->n = fi->n;
    s->nparams = fi->nparams;
    s->state = fi->state;
    s->friction_events = fi->friction_events;
    s->time = fi->time;
    double *d = s->data;
    memcpy(d, fi->q, n * sizeof(double));
    memcpy(d + n, fi->qd, n * sizeof(double));
    memcpy(d + 2 * n, fi->dir, n * sizeof(double));
    memcpy(d + 3 * n, fi->tau, n * sizeof(double));
    memcpy(d + 4 * n, fi->f_ext, 3 * sizeof(double));
    memcpy(d + 4 * n + 3, fi->n_ext, 3 * sizeof(double));
    for (size_t i = 0; i < n; ++i) d[4 * n + 6 + i] = fi->stuck[i];
    for (size_t i = 0; i < n; ++i) d[5 * n + 6 + i] = fi->starting[i];
    memcpy(d + 6 * n + 6, fi->dtau, n * sizeof(double));
    memcpy(d + 7 * n + 6, fi->df_ext, 3 * sizeof(double));
    memcpy(d + 7 * n + 9, fi->dn_ext, 3 * sizeof(double));
    for (size_t i = 0; i < n; ++i) d[7 * n + 12 + i] = fi->at_limit[i];
    d[8 * n + 12] = fi->limit_events;
    double *p = saved_params(fi, s);
    for (int k = 0; k < fi->nvars; ++k)
        if (fi->vars[k].causality == CA_PARAMETER) *p++ = fi->vars[k].real ? *fi->vars[k].real : *fi->vars[k].integer;
    /* The integrator restarts here, in this run and in any run restored from s:
     * both continue from identical solver states, so they agree bitwise. */
    if (fi->state == ST_STEP && fmu_integrator_restart(fi)) {
        fmu_free_state(s);
        return FMU_ERROR;
    }
    *out = s;
    return FMU_OK;
}

/* The parameters of a saved state; the model is finalized again where one differs. */
static void restore_params(fmu_instance *fi, const double *p)
{
    for (int k = 0; k < fi->nvars; ++k) {
        fmu_var *x = &fi->vars[k];
        if (x->causality != CA_PARAMETER) continue;
        const double v = *p++;
        const double now = x->real ? *x->real : *x->integer;
        if (v == now) continue;
        if (x->real) *x->real = v;
        else *x->integer = (int)v;
        fi->model->finalized = 0;
    }
}

fmu_status fmu_set_state(fmu_instance *fi, const fmu_saved *s)
{
    if (fi->controller) return no_states(fi, "SetFMUState");
    if (!is_saved_state(fi, s)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetFMUState: not a state of a %d-joint instance of this FMU", fi->n);
        return FMU_ERROR;
    }
    const char *bad = invalid_state(fi, (fmu_saved *)s);
    if (bad) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetFMUState: %s", bad);
        return FMU_ERROR;
    }
    const size_t n = (size_t)fi->n;
    const double *d = s->data;
    restore_params(fi, saved_params(fi, (fmu_saved *)s));
    fmu_apply_codes(fi);
    /* Before ExitInitializationMode parameters may be anything; after it, they were valid when saved. */
    const int stepping = s->state == ST_STEP || s->state == ST_STEP_DISCARDED || s->state == ST_TERMINATED ||
                         s->state == ST_EVENT || s->state == ST_CONTINUOUS;
    if (stepping && !fi->model->finalized && manip_finalize(fi->model)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SetFMUState: invalid parameter: %s", manip_error(fi->model));
        return FMU_ERROR;
    }
    fi->state = (fmu_state)s->state;
    fi->friction_events = s->friction_events;
    fi->time = s->time;
    memcpy(fi->q, d, n * sizeof(double));
    memcpy(fi->qd, d + n, n * sizeof(double));
    memcpy(fi->dir, d + 2 * n, n * sizeof(double));
    memcpy(fi->tau, d + 3 * n, n * sizeof(double));
    memcpy(fi->f_ext, d + 4 * n, 3 * sizeof(double));
    memcpy(fi->n_ext, d + 4 * n + 3, 3 * sizeof(double));
    for (size_t i = 0; i < n; ++i) fi->stuck[i] = d[4 * n + 6 + i] != 0.0;
    for (size_t i = 0; i < n; ++i) fi->starting[i] = d[5 * n + 6 + i] != 0.0;
    memcpy(fi->dtau, d + 6 * n + 6, n * sizeof(double));
    memcpy(fi->df_ext, d + 7 * n + 6, 3 * sizeof(double));
    memcpy(fi->dn_ext, d + 7 * n + 9, 3 * sizeof(double));
    for (size_t i = 0; i < n; ++i) fi->at_limit[i] = (int)d[7 * n + 12 + i];
    fi->limit_events = (int)d[8 * n + 12];
    fi->outputs_valid = 0;
    fi->last_successful_time = fi->time;
    if (fi->state == ST_INSTANTIATED || fi->state == ST_INITIALIZATION) {
        fmu_integrator_free(fi); /* ExitInitializationMode creates it */
    } else if (!fi->model_exchange) {
        if ((!fi->cv && fmu_integrator_create(fi)) || fmu_integrator_restart(fi)) return FMU_ERROR;
    }
    return FMU_OK;
}

void fmu_free_state(fmu_saved *s) { free(s); }

fmu_status fmu_serialize(fmu_instance *fi, const fmu_saved *s, unsigned char *buf, size_t size)
{
    if (fi->controller) return no_states(fi, "SerializeFMUState");
    const size_t need = fmu_state_size(fi);
    if (!is_saved_state(fi, s)) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SerializeFMUState: not a state of a %d-joint instance of this FMU",
                fi->n);
        return FMU_ERROR;
    }
    if (!buf || size < need) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "SerializeFMUState: buffer of %llu bytes, need %llu",
                (unsigned long long)size, (unsigned long long)need);
        return FMU_ERROR;
    }
    const unsigned head[8] = {SERIAL_MAGIC, SERIAL_VERSION, (unsigned)s->n, (unsigned)s->state,
                              (unsigned)s->friction_events, fi->token_hash, 0u, (unsigned)s->nparams};
    memcpy(buf, head, sizeof head);
    memcpy(buf + SERIAL_HEADER, &s->time, sizeof(double));
    memcpy(buf + SERIAL_HEADER + sizeof(double), s->data, saved_doubles(fi) * sizeof(double));
    const unsigned crc = state_crc(buf, need);
    memcpy(buf + SERIAL_CRC_AT, &crc, sizeof crc);
    return FMU_OK;
}

fmu_status fmu_deserialize(fmu_instance *fi, const unsigned char *buf, size_t size, fmu_saved **out)
{
    if (fi->controller) return no_states(fi, "DeserializeFMUState");
    const size_t need = fmu_state_size(fi);
    unsigned head[8];
    const char *bad = NULL;
    if (!buf || !out) bad = "no buffer";
    else if (*out && !is_saved_state(fi, *out)) bad = "*FMUState is not a state of this FMU";
    else if (size != need) bad = "the size is not that of a state of this FMU";
    else {
        memcpy(head, buf, sizeof head);
        if (head[0] != SERIAL_MAGIC) bad = "no state magic (not a serialized state of this FMU)";
        else if (head[1] != SERIAL_VERSION) bad = "an unknown format version";
        else if (head[6] != state_crc(buf, size)) bad = "the checksum does not match (corrupted)";
        else if (head[2] != (unsigned)fi->n) bad = "it is the state of a robot with another number of joints";
        else if (head[7] != (unsigned)fi->nparams) bad = "it is the state of a robot with other parameters";
        else if (head[5] != fi->token_hash) bad = "it is the state of another FMU (its GUID differs)";
    }
    if (bad) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "DeserializeFMUState: %llu bytes refused: %s",
                (unsigned long long)size, bad);
        return FMU_ERROR;
    }
    fmu_saved *s = malloc(saved_size(fi)); /* checked here before it reaches *out */
    if (!s) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "out of memory deserializing the FMU state");
        return FMU_ERROR;
    }
    s->magic = STATE_MAGIC;
    s->n = fi->n;
    s->nparams = fi->nparams;
    s->state = (int)head[3];
    s->friction_events = (int)head[4];
    memcpy(&s->time, buf + SERIAL_HEADER, sizeof(double));
    memcpy(s->data, buf + SERIAL_HEADER + sizeof(double), saved_doubles(fi) * sizeof(double));
    if ((bad = invalid_state(fi, s))) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "DeserializeFMUState: %s", bad);
        free(s);
        return FMU_ERROR;
    }
    if (*out) { /* FMI: a state given in *out (one of ours) is overwritten */
        memcpy(*out, s, saved_size(fi));
        free(s);
    } else {
        *out = s;
    }
    return FMU_OK;
}
