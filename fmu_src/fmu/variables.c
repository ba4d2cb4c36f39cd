/*
 * variables.c: the variable table, i.e. the naming contract of the FMU.
 * Value reference = index in the table. The same table, printed by
 * manip_fmu_describe, becomes modelDescription.xml (harness/fmu_build.py).
 */
#include "instance.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    fmu_instance *fi;
    int count, cap;
} builder;

static fmu_var *add(builder *b, const char *name, var_type t, var_causality c, var_variability v, const char *unit,
                    const char *desc)
{
    if (b->count == b->cap) {
        const int cap = b->cap ? 2 * b->cap : 256;
        fmu_var *nv = realloc(b->fi->vars, (size_t)cap * sizeof *nv);
        if (!nv) return NULL;
        b->fi->vars = nv;
        b->cap = cap;
    }
    fmu_var *x = &b->fi->vars[b->count++];
    memset(x, 0, sizeof *x);
    snprintf(x->name, sizeof x->name, "%s", name);
    x->type = t;
    x->causality = c;
    x->variability = v;
    x->unit = unit;
    x->description = desc;
    x->min = -INFINITY;
    x->max = INFINITY;
    return x;
}

static fmu_var *real(builder *b, const char *name, double *p, var_causality c, var_variability v, const char *unit,
                     const char *desc)
{
    fmu_var *x = add(b, name, VT_REAL, c, v, unit, desc);
    if (x) x->real = p;
    return x;
}

#define PAR(name, ptr, unit, desc) real(b, name, ptr, CA_PARAMETER, VA_FIXED, unit, desc)

/* a 3-vector (or k-vector) of reals named base[1..k] */
static int vec(builder *b, const char *base, double *p, int k, var_causality c, var_variability v, const char *unit,
               const char *desc, var_group g)
{
    char nm[48];
    for (int j = 0; j < k; ++j) {
        snprintf(nm, sizeof nm, "%s[%d]", base, j + 1);
        fmu_var *x = real(b, nm, p + j, c, v, unit, desc);
        if (!x) return -1;
        x->group = g;
    }
    return 0;
}

/* The payload and the tool frame, in the arm's and the controller's tables alike. */
static int tool_parameters(builder *b)
{
    manip_model *m = b->fi->model;
    if (!PAR("payload_mass", &m->payload_mass, "kg", "point-mass payload at payload_com")) return -1;
    if (vec(b, "payload_com", m->payload_com, 3, CA_PARAMETER, VA_FIXED, "m", "payload position in the tool frame",
            G_NONE))
        return -1;
    if (vec(b, "tool_xyz", m->tool_xyz, 3, CA_PARAMETER, VA_FIXED, "m", "tool frame origin in link frame n", G_NONE))
        return -1;
    return vec(b, "tool_rpy", m->tool_rpy, 3, CA_PARAMETER, VA_FIXED, "rad",
               "tool frame orientation in link frame n (URDF roll pitch yaw)", G_NONE);
}

/* The robot's links and joints (friction too, for the arm; a controller's model has none): the same names
 * in the arm FMU and in the controller FMU, so that one set of values parameterizes both. */
static int robot_parameters(builder *b, int with_friction)
{
    fmu_instance *fi = b->fi;
    const int n = fi->n;
    manip_model *m = fi->model;
    char nm[48];
    static const char *qu[2][4] = {{"rad", "rad/s", "rad/s2", "N.m"}, {"m", "m/s", "m/s2", "N"}};
#define CHECK(e) do { if (!(e)) goto oom; } while (0)
    for (int i = 0; i < n; ++i) {
        manip_link *L = &m->link[i];
        char base[32];
        snprintf(nm, sizeof nm, "link[%d].mass", i + 1);
        CHECK(PAR(nm, &L->mass, "kg", "link mass"));
        snprintf(base, sizeof base, "link[%d].com", i + 1);
        CHECK(!vec(b, base, L->com, 3, CA_PARAMETER, VA_FIXED, "m", "centre of mass in link frame", G_NONE));
        snprintf(base, sizeof base, "link[%d].inertia", i + 1);
        CHECK(!vec(b, base, L->inertia, 6, CA_PARAMETER, VA_FIXED, "kg.m2",
                   "inertia about the COM in link axes: Ixx Iyy Izz Ixy Ixz Iyz (tensor entries)", G_NONE));
    }
    for (int i = 0; i < n; ++i) {
        manip_joint *J = &m->joint[i];
        const int p = J->type == MANIP_PRISMATIC;
        struct { const char *f; double *ptr; const char *unit; const char *desc; } jp[] = {
            {"viscous", &J->friction.viscous, p ? "N.s/m" : "N.m.s/rad", "viscous friction coefficient"},
            {"coulomb", &J->friction.coulomb, qu[p][3], "Coulomb friction while sliding (dynamic coefficient)"},
            {"static", &J->friction.static_, qu[p][3], "break-away friction at rest (static coefficient)"},
            {"stribeck_velocity", &J->friction.stribeck_velocity, qu[p][1],
             "Stribeck velocity (0: no Stribeck curve)"},
            {"smooth_velocity", &J->friction.smooth_velocity, qu[p][1], "velocity scale of the smooth (tanh) friction"},
            {"armature", &J->armature, p ? "kg" : "kg.m2", "rotor inertia reflected to the joint"},
        };
        for (size_t k = with_friction ? 0 : 5; k < sizeof jp / sizeof jp[0]; ++k) { /* jp[5]: armature */
            snprintf(nm, sizeof nm, "joint[%d].%s", i + 1, jp[k].f);
            CHECK(PAR(nm, jp[k].ptr, jp[k].unit, jp[k].desc));
        }
        if (J->frame == MANIP_URDF) {
            char base[32];
            snprintf(base, sizeof base, "joint[%d].xyz", i + 1);
            CHECK(!vec(b, base, J->xyz, 3, CA_PARAMETER, VA_FIXED, "m", "joint origin in the parent link frame (URDF)",
                       G_NONE));
            snprintf(base, sizeof base, "joint[%d].rpy", i + 1);
            CHECK(!vec(b, base, J->rpy, 3, CA_PARAMETER, VA_FIXED, "rad", "joint orientation (URDF roll pitch yaw)",
                       G_NONE));
            snprintf(base, sizeof base, "joint[%d].axis", i + 1);
            CHECK(!vec(b, base, J->axis, 3, CA_PARAMETER, VA_FIXED, "1", "joint axis in the joint frame (URDF)",
                       G_NONE));
        } else {
            const char *conv = J->frame == MANIP_DH ? "classic DH" : "modified DH (Craig, a_{i-1})";
            struct { const char *f; double *ptr; const char *unit; } dh[] = {
                {"a", &J->a, "m"}, {"alpha", &J->alpha, "rad"}, {"d", &J->d, "m"}, {"theta", &J->theta, "rad"}};
            for (size_t k = 0; k < 4; ++k) {
                snprintf(nm, sizeof nm, "joint[%d].%s", i + 1, dh[k].f);
                CHECK(PAR(nm, dh[k].ptr, dh[k].unit, conv));
            }
        }
    }
    return 0;
oom:
    return -1;
#undef CHECK
}

int fmu_build_variables(fmu_instance *fi)
{
    builder bb = {fi, 0, 0}, *b = &bb;
    const int n = fi->n;
    manip_model *m = fi->model;
    char nm[48];
    fmu_var *x;
#define CHECK(e) do { if (!(e)) goto oom; } while (0)

    CHECK(x = real(b, "time", &fi->time, CA_INDEPENDENT, VA_CONTINUOUS, "s", "simulation time"));
    /* inputs */
    for (int i = 0; i < n; ++i) {
        const int rev = m->joint[i].type == MANIP_REVOLUTE;
        snprintf(nm, sizeof nm, "tau[%d]", i + 1);
        CHECK(real(b, nm, &fi->tau[i], CA_INPUT, VA_CONTINUOUS, rev ? "N.m" : "N",
                   rev ? "joint torque (actuator)" : "joint force (actuator)"));
    }
    CHECK(!vec(b, "f_ext", fi->f_ext, 3, CA_INPUT, VA_CONTINUOUS, "N",
               "external force on the tool frame origin, base coordinates (tau += J^T w)", G_NONE));
    CHECK(!vec(b, "n_ext", fi->n_ext, 3, CA_INPUT, VA_CONTINUOUS, "N.m",
               "external moment on the tool frame, base coordinates (tau += J^T w)", G_NONE));
    /* outputs */
    static const char *qu[2][4] = {{"rad", "rad/s", "rad/s2", "N.m"}, {"m", "m/s", "m/s2", "N"}};
    for (int i = 0; i < n; ++i) {
        const int p = m->joint[i].type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "q[%d]", i + 1);
        CHECK(x = real(b, nm, &fi->q[i], CA_OUTPUT, VA_CONTINUOUS, qu[p][0], "joint position"));
        x->group = G_STATE;
        snprintf(nm, sizeof nm, "qd[%d]", i + 1);
        CHECK(x = real(b, nm, &fi->qd[i], CA_OUTPUT, VA_CONTINUOUS, qu[p][1], "joint velocity"));
        x->group = G_STATE;
        snprintf(nm, sizeof nm, "qdd[%d]", i + 1);
        CHECK(x = real(b, nm, &fi->qdd[i], CA_OUTPUT, VA_CONTINUOUS, qu[p][2], "joint acceleration"));
        x->group = G_DYNAMICS;
        snprintf(nm, sizeof nm, "tau_friction[%d]", i + 1);
        CHECK(x = real(b, nm, &fi->tau_f[i], CA_OUTPUT, VA_CONTINUOUS, qu[p][3],
                       "joint friction (tau = M qdd + V + G + tau_friction), the reaction while stuck"));
        x->group = G_DYNAMICS;
        snprintf(nm, sizeof nm, "stuck[%d]", i + 1);
        CHECK(x = add(b, nm, VT_BOOL, CA_OUTPUT, VA_DISCRETE, NULL, "joint is stuck (stick-slip friction)"));
        x->integer = &fi->stuck[i];
        x->group = G_DYNAMICS;
    }
    CHECK(!vec(b, "p_tool", fi->p_tool, 3, CA_OUTPUT, VA_CONTINUOUS, "m", "tool frame position, base coordinates",
               G_POSE));
    CHECK(!vec(b, "quat_tool", fi->quat_tool, 4, CA_OUTPUT, VA_CONTINUOUS, "1",
               "tool frame orientation, unit quaternion (w, x, y, z), base coordinates", G_POSE));
    CHECK(x = real(b, "kinetic_energy", &fi->kinetic_energy, CA_OUTPUT, VA_CONTINUOUS, "J",
                   "kinetic energy 1/2 qd^T M qd"));
    x->group = G_ENERGY;
    CHECK(x = real(b, "potential_energy", &fi->potential_energy, CA_OUTPUT, VA_CONTINUOUS, "J",
                   "potential energy -sum m_i g^T p_Ci"));
    x->group = G_ENERGY;
    CHECK(x = add(b, "friction_events", VT_INT, CA_OUTPUT, VA_DISCRETE, NULL,
                  "number of stick and slip transitions so far"));
    x->integer = &fi->friction_events;

    /* parameters */
    for (int i = 0; i < n; ++i) {
        const int p = m->joint[i].type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "q0[%d]", i + 1);
        CHECK(PAR(nm, &fi->q0[i], qu[p][0], "initial joint position"));
        snprintf(nm, sizeof nm, "qd0[%d]", i + 1);
        CHECK(PAR(nm, &fi->qd0[i], qu[p][1], "initial joint velocity"));
    }
    CHECK(!vec(b, "gravity", m->gravity, 3, CA_PARAMETER, VA_FIXED, "m/s2", "gravity vector, base coordinates",
               G_NONE));
    CHECK(x = add(b, "friction_model", VT_ENUM, CA_PARAMETER, VA_FIXED, NULL,
                  "joint friction: none, smooth (tanh) or stick_slip (state events)"));
    x->integer = &fi->friction_model_enum;
    x->declared = "FrictionModel";
    x->min = 0; x->max = 2;
    CHECK(x = add(b, "integrator", VT_ENUM, CA_PARAMETER, VA_FIXED, NULL,
                  "CVODE method: adams (Adams-Moulton, the default: fixed-point iteration, and a dense "
                  "Newton on the analytic Jacobian while the arm is stiff) or bdf (Newton always, for stiff setups)"));
    x->integer = &fi->integrator_enum;
    x->declared = "Integrator";
    x->min = 0; x->max = 1;
    CHECK(x = PAR("max_step", &fi->max_step, "s", "largest internal CVODE step (0: no limit)"));
    x->min = 0;
    CHECK(!tool_parameters(b));
    CHECK(!robot_parameters(b, 1));
    /* Hard stops (joint_limits.c): after every earlier variable, whose value references they leave as they were. */
    for (int i = 0; i < n; ++i) {
        manip_joint *J = &m->joint[i];
        const int p = J->type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "joint[%d].lower", i + 1);
        CHECK(x = PAR(nm, &J->lower, qu[p][0], "lower stop (-inf: none)"));
        x->infinite_ok = 1;
        snprintf(nm, sizeof nm, "joint[%d].upper", i + 1);
        CHECK(x = PAR(nm, &J->upper, qu[p][0], "upper stop (+inf: none)"));
        x->infinite_ok = 1;
        snprintf(nm, sizeof nm, "joint[%d].restitution", i + 1);
        CHECK(x = PAR(nm, &J->restitution, "1", "coefficient of restitution at the stops: qd+ = -e qd- (0: plastic)"));
        x->min = 0.0;
        x->max = 1.0;
        snprintf(nm, sizeof nm, "joint[%d].effort_limit", i + 1);
        CHECK(x = PAR(nm, &J->effort_limit, qu[p][3], "the actuator's tau is clipped to +-effort_limit (0 or +inf: none)"));
        x->min = 0.0;
        x->infinite_ok = 1;
    }
    for (int i = 0; i < n; ++i) {
        const int p = m->joint[i].type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "at_limit[%d]", i + 1);
        CHECK(x = add(b, nm, VT_INT, CA_OUTPUT, VA_DISCRETE, NULL, "joint rests on a stop: -1 lower, 0 free, +1 upper"));
        x->integer = &fi->at_limit[i];
        snprintf(nm, sizeof nm, "tau_limit[%d]", i + 1);
        CHECK(x = real(b, nm, &fi->tau_limit[i], CA_OUTPUT, VA_CONTINUOUS, qu[p][3],
                       "the stop's reaction (M qdd + V + G + tau_friction = tau + tau_limit)"));
        x->group = G_DYNAMICS;
    }
    CHECK(x = add(b, "limit_events", VT_INT, CA_OUTPUT, VA_DISCRETE, NULL,
                  "number of impacts on the stops and departures from them so far"));
    x->integer = &fi->limit_events;
    /* Model Exchange's event indicators as variables (FMI 3 lists them in ModelStructure by value reference) */
    for (int k = 0; k < 2 * n; ++k) {
        snprintf(nm, sizeof nm, "event_indicator[%d]", k + 1);
        CHECK(x = real(b, nm, &fi->z[k], CA_LOCAL, VA_CONTINUOUS, NULL,
                       k < n ? "stick-slip indicator of a joint (Model Exchange): > 0 within its friction mode"
                             : "stop indicator of a joint (Model Exchange): > 0 off its stop, or while it rests there"));
        x->group = G_EVENTS;
    }
    /* Integer twins of the Enumerations, for importers that ignore Enumeration variables (libcosim) */
    CHECK(x = add(b, "friction_model_code", VT_INT, CA_PARAMETER, VA_FIXED, NULL,
                  "friction_model as an Integer: -1 as friction_model; 0 none, 1 smooth, 2 stick_slip"));
    x->integer = &fi->friction_model_code;
    x->min = -1; x->max = 2;
    CHECK(x = add(b, "integrator_code", VT_INT, CA_PARAMETER, VA_FIXED, NULL,
                  "integrator as an Integer: -1 as integrator; 0 bdf, 1 adams"));
    x->integer = &fi->integrator_code;
    x->min = -1; x->max = 1;
    fi->nvars = b->count;
    return 0;
oom:
    return -1;
#undef CHECK
}

fmu_var *fmu_lookup(fmu_instance *fi, unsigned vr) { return vr < (unsigned)fi->nvars ? &fi->vars[vr] : NULL; }

int fmu_find_by_name(const fmu_instance *fi, const char *name)
{
    for (int k = 0; k < fi->nvars; ++k)
        if (strcmp(fi->vars[k].name, name) == 0) return k;
    return -1;
}

/* A controller FMU's table (controller.c): its inputs and output by the arm's names (q, qd, tau), the
 * reference, the gains and limits, the internal reference, then the robot model's parameters by the arm's
 * names (a set of values for the arm parameterizes its controller's model too). */
int fmu_controller_variables(fmu_instance *fi)
{
    builder bb = {fi, 0, 0}, *b = &bb;
    const int n = fi->n;
    manip_model *m = fi->model;
    fmu_controller *c = fi->ctrl;
    static const char *qu[2][4] = {{"rad", "rad/s", "rad/s2", "N.m"}, {"m", "m/s", "m/s2", "N"}};
    char nm[48];
    fmu_var *x;
#define CHECK(e) do { if (!(e)) return -1; } while (0)
    CHECK(x = real(b, "time", &fi->time, CA_INDEPENDENT, VA_CONTINUOUS, "s", "simulation time"));
    struct { const char *base; double *p; int unit; const char *desc; } in[] = {
        {"q", c->q, 0, "measured joint position"},
        {"qd", c->qd, 1, "measured joint velocity"},
        {"q_ref", c->q_ref, 0, "reference joint position (unused with ref_internal)"},
        {"qd_ref", c->qd_ref, 1, "reference joint velocity (unused with ref_internal)"},
        {"qdd_ref", c->qdd_ref, 2, "reference joint acceleration (ct; unused with ref_internal)"},
    };
    for (size_t k = 0; k < sizeof in / sizeof in[0]; ++k)
        for (int i = 0; i < n; ++i) {
            const int p = m->joint[i].type == MANIP_PRISMATIC;
            snprintf(nm, sizeof nm, "%s[%d]", in[k].base, i + 1);
            CHECK(real(b, nm, &in[k].p[i], CA_INPUT, VA_CONTINUOUS, qu[p][in[k].unit], in[k].desc));
        }
    for (int i = 0; i < n; ++i) {
        const int p = m->joint[i].type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "tau[%d]", i + 1);
        CHECK(x = real(b, nm, &c->tau[i], CA_OUTPUT, VA_CONTINUOUS, qu[p][3], "the controller's joint torque (force)"));
        x->group = G_DYNAMICS;
    }
    for (int i = 0; i < n; ++i) {
        const int p = m->joint[i].type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "kp[%d]", i + 1);
        CHECK(x = PAR(nm, &c->kp[i], NULL, "proportional gain (pd: N.m/rad as tau/e; ct: on the acceleration)"));
        x->min = 0.0;
        snprintf(nm, sizeof nm, "kd[%d]", i + 1);
        CHECK(x = PAR(nm, &c->kd[i], NULL, "derivative gain"));
        x->min = 0.0;
        snprintf(nm, sizeof nm, "tau_max[%d]", i + 1);
        CHECK(x = PAR(nm, &c->tau_max[i], qu[p][3], "|tau| is clipped to tau_max (0 or +inf: no clipping)"));
        x->min = 0.0;
        x->infinite_ok = 1;
    }
    CHECK(x = add(b, "ref_internal", VT_BOOL, CA_PARAMETER, VA_FIXED, NULL,
                  "reference q_ref = ref_q0 + ref_amplitude (1 - cos 2 pi ref_frequency t) instead of the inputs"));
    x->integer = &c->ref_internal;
    x->min = 0; x->max = 1;
    for (int i = 0; i < n; ++i) {
        const int p = m->joint[i].type == MANIP_PRISMATIC;
        snprintf(nm, sizeof nm, "ref_q0[%d]", i + 1);
        CHECK(PAR(nm, &c->ref_q0[i], qu[p][0], "internal reference: start position"));
        snprintf(nm, sizeof nm, "ref_amplitude[%d]", i + 1);
        CHECK(PAR(nm, &c->ref_amplitude[i], qu[p][0], "internal reference: amplitude A"));
    }
    CHECK(x = PAR("ref_frequency", &c->ref_frequency, "Hz", "internal reference: frequency"));
    x->min = 0.0;
    CHECK(!vec(b, "gravity", m->gravity, 3, CA_PARAMETER, VA_FIXED, "m/s2", "gravity vector, base coordinates",
               G_NONE));
    CHECK(!tool_parameters(b));
    CHECK(!robot_parameters(b, 0));
    fi->nvars = b->count;
    return 0;
#undef CHECK
}
