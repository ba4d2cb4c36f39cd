/*
 * events.c: the arm's modes and their events, for the Co-Simulation integrator (integrator.c, which finds
 * the roots with CVODE) and for Model Exchange (model_exchange.c, whose importer finds them): the event
 * indicators, the impacts on the stops, the stick-slip transitions and the choice of a consistent mode.
 * integrator.c's comment describes the indicators and their offsets.
 */
#include "instance.h"

#include <math.h>
#include <string.h>

/* The velocity below which a joint released from rest counts as not yet under way. */
double fmu_start_velocity(const fmu_instance *fi) { return 10.0 * fi->tolerance * FMU_ATOL_SCALE; }

/* A joint set on its bound by an event and moving off it starts with a distance of exactly 0, which CVODE takes
 * for a root at once, again and again: the distance indicator is offset by far less than any tolerance (a
 * joint hits when it is this far beyond its bound, and is set back on it). */
#define STOP_MARGIN 1e-12

/* The distance from a stop below which a joint that left it from rest counts as not yet off it. */
static double start_distance(const fmu_instance *fi) { return 10.0 * fi->tolerance * FMU_ATOL_SCALE; }

/* The stop indicator of a free joint: its distance to the stop (to the nearer one, scaled, for two). */
static double stop_distance(const manip_joint *J, double q)
{
    const int lo = isfinite(J->lower), hi = isfinite(J->upper);
    if (lo && hi) return J->upper > J->lower ? (J->upper - q) * (q - J->lower) / (J->upper - J->lower) : 0.0;
    return hi ? J->upper - q : q - J->lower;
}


/* The event indicators at (t, x) in the current mode, each positive in its mode and ending it where it falls
 * through 0 (integrator.c's comment explains the offsets). friction (n, may be NULL): g = dir qd (+ v_start
 * while a joint released from rest creeps) for a sliding joint, static - |tau_f| for a stuck one, 1 where
 * friction has no modes or the joint is on a stop. stop (n, may be NULL): the distance to the stop for a free
 * joint, the reaction -at_limit tau_limit on one, 1 for a stuck joint or one without stops. tau_f_known (may
 * be NULL): the friction torques of a solve at (t, x) in this mode, used in place of one where no joint is on
 * a stop. */
int fmu_event_indicators(fmu_instance *fi, double t, const double *x, const double *tau_f_known, double *friction,
                         double *stop)
{
    const int n = fi->n;
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    double *tau_limit = fi->scratch + 5 * n; /* [4n, 5n) is the constrained solve's; J is not needed here */
    int nlocked = fmu_count_locked(fi), on_stop = 0;
    for (int i = 0; i < n; ++i) on_stop |= fi->at_limit[i] != 0;
    if (nlocked && !on_stop && tau_f_known)
        memcpy(tau_f, tau_f_known, (size_t)n * sizeof(double));
    else if (nlocked && (fmu_applied_torque(fi, t, x, tau) ||
                         manip_constrained_solve(fi->model, x, x + n, tau, fi->friction_model, fi->stuck, fi->at_limit,
                                                 fi->dir, qdd, tau_f, tau_limit)))
        return -1;
    if (friction) {
        const int modes = fi->friction_model == FMU_FRICTION_STICK_SLIP;
        if (modes) manip_stick_slip_indicators(fi->model, fi->stuck, fi->dir, x + n, tau_f, friction);
        const double v_start = fmu_start_velocity(fi);
        for (int i = 0; i < n; ++i) {
            if (!modes || fi->at_limit[i]) friction[i] = 1.0; /* no friction mode to leave */
            else if (fi->starting[i] && !fi->stuck[i]) friction[i] += v_start;
        }
    }
    if (stop) {
        const double q_start = start_distance(fi);
        for (int i = 0; i < n; ++i) {
            const manip_joint *J = &fi->model->joint[i];
            /* A joint that left its stop from rest (starting) creeps off it at first: its indicator has an offset, as
             * the stick-slip one of a joint released from rest. A stuck joint does not move until it slips (an
             * event of its own): its distance is constant, and 0 where friction holds it on a bound, which CVODE
             * would report as a root at every step; it has none. */
            stop[i] = !(isfinite(J->lower) || isfinite(J->upper)) ? 1.0
                      : fi->at_limit[i] ? -fi->at_limit[i] * tau_limit[i]
                      : fi->stuck[i]    ? 1.0
                                        : stop_distance(J, x[i]) + (fi->starting[i] ? q_start : 0.0) +
                                           STOP_MARGIN * (1.0 + fabs(x[i]));
        }
    }
    return 0;
}

/* At a communication point (Co-Simulation) or a completed integrator step (Model Exchange): a joint released
 * from rest that is under way, and off any stop, drops its indicators' offsets, keeping their signs. */
void fmu_update_starting(fmu_instance *fi)
{
    const double v_start = fmu_start_velocity(fi), q_start = start_distance(fi);
    for (int i = 0; i < fi->n; ++i)
        if (fi->starting[i] && fi->dir[i] * fi->qd[i] > v_start &&
            (!(isfinite(fi->model->joint[i].lower) || isfinite(fi->model->joint[i].upper)) ||
             stop_distance(&fi->model->joint[i], fi->q[i]) > q_start))
            fi->starting[i] = 0;
}

/* The stop joint i touches at q: +1 its upper bound, -1 its lower bound, 0 neither; where lower = upper,
 * the one that `toward` points at. */
static int touching(const manip_joint *J, double q, double toward)
{
    if (q >= J->upper && q <= J->lower) return toward < 0.0 ? -1 : 1;
    return q >= J->upper ? 1 : (q <= J->lower ? -1 : 0);
}

static const char *side_name(int side) { return side > 0 ? "upper" : "lower"; }

/* A consistent mode at the current (q, qd): at initialization, after events, and where the inputs jump.
 * Moving joints are free. A free joint at rest on a bound that it accelerates into comes to rest on the
 * stop. Of the rest, the most violated condition is fixed first, one at a time: a stuck joint whose friction
 * exceeds its static limit slips (onto the stop if it slips into one), and a joint on a stop whose reaction
 * would pull it onto the stop leaves it (to be held by friction if it can). Writes the number of joints
 * that slipped into *released and whether any mode changed into *changed (either may be NULL). Joints that
 * left their stop at this event (left_stop, may be NULL) or slip off it are not put back on it: their
 * acceleration off the stop is what the root found, and the rounding of qdd at the root is not. */
static int select_modes(fmu_instance *fi, double t, const int *left_stop, int *released, int *changed)
{
    const int n = fi->n;
    manip_model *m = fi->model;
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    double *tau_limit = fi->scratch + 5 * n;
    const int stick = fi->friction_model == FMU_FRICTION_STICK_SLIP;
    int was_stuck[MANIP_MAX_DOF], slipped[MANIP_MAX_DOF], left[MANIP_MAX_DOF], count = 0, change = 0, settled = 0;
    memcpy(was_stuck, fi->stuck, (size_t)n * sizeof(int));
    memset(slipped, 0, (size_t)n * sizeof(int));
    for (int i = 0; i < n; ++i) left[i] = left_stop && left_stop[i];
    if (fmu_applied_torque(fi, t, fi->q, tau)) return -1;
    for (int i = 0; i < n; ++i) {
        if (fi->qd[i] != 0.0) {
            change |= fi->stuck[i] || fi->at_limit[i];
            fi->stuck[i] = 0;
            fi->at_limit[i] = 0;
            fi->dir[i] = fi->qd[i] > 0.0 ? 1.0 : -1.0;
        } else if (!stick) {
            fi->stuck[i] = 0;
        }
    }
    for (int iter = 0; iter < 4 * n + 4; ++iter) {
        if (manip_constrained_solve(m, fi->q, fi->qd, tau, fi->friction_model, fi->stuck, fi->at_limit, fi->dir, qdd,
                                    tau_f, tau_limit)) {
            fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "mode selection failed: %s", manip_error(m));
            return -1;
        }
        int landed = 0;
        for (int i = 0; i < n; ++i) {
            if (fi->stuck[i] || fi->at_limit[i] || fi->qd[i] != 0.0 || left[i] || slipped[i]) continue;
            const int side = touching(&m->joint[i], fi->q[i], qdd[i]);
            if (side && side * qdd[i] > 0.0) {
                fi->at_limit[i] = side;
                landed = change = 1;
                fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: joint %d rests on its %s stop", t, i + 1, side_name(side));
            }
        }
        if (landed) continue;
        int worst = -1;
        double excess = 0.0;
        for (int i = 0; i < n; ++i) {
            const double e = fi->stuck[i] ? fabs(tau_f[i]) - m->joint[i].friction.static_
                                          : (fi->at_limit[i] ? fi->at_limit[i] * tau_limit[i] : 0.0);
            if (e > excess) { excess = e; worst = i; }
        }
        if (worst < 0) { settled = 1; break; }
        change = 1;
        if (fi->stuck[worst]) {
            const double d = tau_f[worst] > 0.0 ? 1.0 : -1.0;
            const int side = touching(&m->joint[worst], fi->q[worst], d);
            fi->stuck[worst] = 0;
            if (side == (int)d) {
                fi->at_limit[worst] = side; /* slips into its stop: rests on it */
            } else {
                fi->dir[worst] = d;
                slipped[worst] = 1;
                ++count;
            }
        } else {
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d leaves its %s stop (tau_limit = %g)", t, worst + 1,
                    side_name(fi->at_limit[worst]), tau_limit[worst]);
            fi->dir[worst] = -fi->at_limit[worst]; /* off the stop */
            left[worst] = 1;
            fi->at_limit[worst] = 0;
            ++fi->limit_events;
            if (stick) fi->stuck[worst] = 1; /* candidate: kept if friction holds it */
        }
    }
    if (!settled) {
        fmu_log(fi, FMU_ERROR, LOG_STATUS_ERROR, "t = %.9g: no consistent friction and stop mode in %d solves", t,
                4 * n + 4);
        return -1;
    }
    for (int i = 0; i < n; ++i)
        if (fi->stuck[i] || fi->at_limit[i]) fi->starting[i] = 0;
        else if ((was_stuck[i] || slipped[i] || left[i]) && fi->qd[i] == 0.0) fi->starting[i] = 1;
    if (released) *released = count;
    if (changed) *changed = change;
    return 0;
}

/* The velocity below which a joint rebounding from a stop comes to rest on it (see impact). */
static double rest_velocity(const fmu_instance *fi) { return fmu_start_velocity(fi); }

/* The impact of the joints in hit[] (-1/+1: moving into that stop) on their stops: qd jumps by M^-1 p
 * (core: manip_limit_impact) with every joint in contact, resting ones included. A joint that rebounds
 * slower than the integration resolves comes to rest (Zeno): below rest_velocity, or where the bounce it
 * starts would rise less than the integration resolves of q there against the acceleration that pushes it
 * back, qd^2 < 2 a h_min with h_min = 10 (rtol |q| + atol); so does a joint in contact that the impulses set
 * moving off its stop that slowly. hit may be all 0: joints that touch their bound (no velocity into it).
 * Joints in left (may be NULL) left their stop at this event and take no part. Joints the impulses set moving leave their friction mode. */
static int impact(fmu_instance *fi, double t, const int *hit, const int *left)
{
    const int n = fi->n;
    manip_model *m = fi->model;
    int contact[MANIP_MAX_DOF] = {0}, rest[MANIP_MAX_DOF] = {0};
    double e[MANIP_MAX_DOF] = {0}, qd_minus[MANIP_MAX_DOF];
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    memcpy(qd_minus, fi->qd, (size_t)n * sizeof(double));
    for (int i = 0; i < n; ++i) {
        /* on a bound: hitting it, resting on it, or moving off it (the others' impulses may push it back on) */
        contact[i] = fi->at_limit[i] ? fi->at_limit[i]
                     : hit[i]        ? hit[i]
                     : left && left[i] ? 0 /* it left its stop at this event: the reaction pulls it off */
                                       : touching(&m->joint[i], fi->q[i], fi->qd[i]);
        e[i] = hit[i] ? m->joint[i].restitution : 0.0;
        if (e[i] * fabs(qd_minus[i]) < rest_velocity(fi)) e[i] = 0.0;
    }
    const double atol = fi->tolerance * FMU_ATOL_SCALE;
    for (int pass = 0; pass < 2; ++pass) {
        if (manip_limit_impact(m, fi->q, qd_minus, contact, e, fi->qd, NULL)) return -1;
        /* in contact and not moving away (to within the solve's rounding): at rest on the stop */
        for (int i = 0; i < n; ++i) rest[i] = contact[i] && contact[i] * fi->qd[i] >= 0.0 ? contact[i] : 0;
        if (pass) break;
        /* the acceleration back onto the stop of each rebounding joint, the resting ones held */
        if (fmu_applied_torque(fi, t, fi->q, tau) ||
            manip_constrained_solve(m, fi->q, fi->qd, tau, fi->friction_model, NULL, rest, fi->dir, qdd, tau_f, NULL))
            return -1;
        int zeno = 0;
        for (int i = 0; i < n; ++i) {
            if (!contact[i] || rest[i] || (hit[i] && e[i] == 0.0)) continue;
            /* a joint moving off its stop (rebounding, or set moving by the others' impulses) that the acceleration
             * pushes back on before it rises further than the integration resolves of q there, 10 (rtol |q| + atol):
             * at rest on the stop instead */
            const double a = contact[i] * qdd[i], height = 10.0 * (fi->tolerance * fabs(fi->q[i]) + atol);
            if (a > 0.0 && fi->qd[i] * fi->qd[i] < 2.0 * a * height) {
                e[i] = 0.0;
                if (!hit[i]) qd_minus[i] = 0.0; /* below the resolution: as if it had not moved */
                zeno = 1;
            }
        }
        if (!zeno) break;
    }
    for (int i = 0; i < n; ++i) {
        if (contact[i]) {
            if (fi->at_limit[i] && !rest[i]) {
                ++fi->limit_events; /* an impulse set a resting joint moving off its stop */
                fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d leaves its %s stop at the impact", t, i + 1,
                        side_name(fi->at_limit[i]));
            }
            fi->at_limit[i] = rest[i];
            if (rest[i]) { fi->qd[i] = 0.0; fi->stuck[i] = 0; fi->starting[i] = 0; }
        }
        if (hit[i]) {
            ++fi->limit_events;
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d hits its %s stop at qd = %.12g: %s %.12g", t, i + 1,
                    side_name(hit[i]), qd_minus[i], rest[i] ? "rests on it, e =" : "rebounds at",
                    rest[i] ? e[i] : fi->qd[i]);
        }
        if (fi->at_limit[i] || fi->qd[i] == qd_minus[i]) continue;
        /* the impulses changed this joint's velocity: a stuck joint slips (friction has no impulse), a sliding
         * one follows its new direction, one brought to rest may stick */
        const double d = fi->qd[i] > 0.0 ? 1.0 : -1.0;
        if (fi->qd[i] == 0.0) {
            fi->stuck[i] = fi->friction_model == FMU_FRICTION_STICK_SLIP;
        } else {
            if (fi->stuck[i]) ++fi->friction_events;
            fi->stuck[i] = 0;
            fi->starting[i] = 0;
            fi->dir[i] = d;
        }
    }
    return 0;
}

int fmu_initial_modes(fmu_instance *fi)
{
    const int n = fi->n;
    int hit[MANIP_MAX_DOF], hits = 0;
    for (int i = 0; i < n; ++i) {
        fi->at_limit[i] = 0;
        fi->stuck[i] = fi->friction_model == FMU_FRICTION_STICK_SLIP && fi->qd[i] == 0.0;
        const int side = touching(&fi->model->joint[i], fi->q[i], fi->qd[i]);
        hit[i] = side * fi->qd[i] > 0.0 ? side : 0; /* starts on a bound moving outward: an impact at the start */
        hits += hit[i] != 0;
    }
    if (hits && impact(fi, fi->time, hit, NULL)) return -1;
    return select_modes(fi, fi->time, NULL, NULL, NULL);
}

/* Events at t, on fi->q and fi->qd (which they change): friction_found[i], joint i's friction indicator
 * crossed 0 (a sliding joint stopped, or a stuck one reached its static limit); stop_found[i], its stop
 * indicator did (a free joint reached a stop, or a joint on a stop has a reaction that crossed 0). */
int fmu_handle_events(fmu_instance *fi, double t, const int *friction_found, const int *stop_found)
{
    const int n = fi->n;
    double *tau = fi->scratch, *tau_f = fi->scratch + 2 * n, *qdd = fi->scratch + 3 * n;
    if (fmu_applied_torque(fi, t, fi->q, tau) ||
        manip_constrained_solve(fi->model, fi->q, fi->qd, tau, fi->friction_model, fi->stuck, fi->at_limit, fi->dir,
                                qdd, tau_f, NULL))
        return -1;
    int stopped = 0, hit[MANIP_MAX_DOF], left[MANIP_MAX_DOF], hits = 0;
    memset(hit, 0, (size_t)n * sizeof(int));
    memset(left, 0, (size_t)n * sizeof(int));
    for (int i = 0; i < n; ++i) {
        if (!friction_found[i] || fi->at_limit[i]) continue;
        ++fi->friction_events;
        if (fi->stuck[i]) {
            fi->stuck[i] = 0;
            fi->starting[i] = 1; /* breaks away from rest */
            fi->dir[i] = tau_f[i] > 0.0 ? 1.0 : -1.0;
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: joint %d slips (|tau_friction| = %g reached static %g)", t,
                    i + 1, fabs(tau_f[i]), fi->model->joint[i].friction.static_);
        } else {
            fi->qd[i] = 0.0; /* exactly at rest */
            fi->stuck[i] = 1; /* candidate: kept if it can hold */
            stopped = 1;
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: joint %d stops (qd crossed 0)", t, i + 1);
        }
    }
    for (int i = 0; i < n; ++i) {
        if (!stop_found[i]) continue;
        const manip_joint *J = &fi->model->joint[i];
        if (fi->at_limit[i]) { /* the reaction crossed 0: the joint leaves its stop from rest */
            fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.12g: joint %d leaves its %s stop", t, i + 1,
                    side_name(fi->at_limit[i]));
            fi->dir[i] = -fi->at_limit[i]; /* off the stop: its indicator starts with an offset (see roots) */
            fi->at_limit[i] = 0;
            left[i] = 1;
            ++fi->limit_events;
            if (fi->friction_model == FMU_FRICTION_STICK_SLIP) fi->stuck[i] = 1; /* candidate */
            continue;
        }
        const int side = fabs(fi->q[i] - J->upper) <= fabs(fi->q[i] - J->lower) ? 1 : -1;
        fi->q[i] = side > 0 ? J->upper : J->lower; /* exactly on the bound (the root is found to within ttol) */
    }
    /* every free joint on a bound moving outward hits; one that touched its bound moving off it (its acceleration
     * turned it back within the root's tolerance) is in contact too, and may come to rest (see impact) */
    int touched = 0;
    for (int i = 0; i < n; ++i) {
        if (fi->at_limit[i] || fi->stuck[i] || left[i]) continue;
        const int side = touching(&fi->model->joint[i], fi->q[i], fi->qd[i]);
        if (side * fi->qd[i] > 0.0) { hit[i] = side; ++hits; }
        else touched |= side != 0;
    }
    if ((hits || touched) && impact(fi, t, hit, left)) return -1;
    int released = 0;
    if (select_modes(fi, t, left, &released, NULL)) return -1;
    if (stopped && released)
        fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: %d joint(s) at rest cannot hold and slide on", t, released);
    return 0;
}


/* Inputs change at communication points: a stuck joint whose reaction now exceeds its static limit breaks
 * away here, a joint on a stop leaves it, a joint at rest on a bound is pushed onto its stop (the indicator
 * jumped, CVODE sees no crossing). */
int fmu_check_modes(fmu_instance *fi, int *changed_out)
{
    int check = fmu_count_locked(fi);
    for (int i = 0; i < fi->n && !check; ++i)
        check = fi->qd[i] == 0.0 && touching(&fi->model->joint[i], fi->q[i], 0.0);
    if (changed_out) *changed_out = 0;
    if (!check) return 0;
    int released = 0, changed = 0;
    if (select_modes(fi, fi->time, NULL, &released, &changed)) return -1;
    if (released) {
        fi->friction_events += released;
        fmu_log(fi, FMU_OK, LOG_EVENTS, "t = %.9g: %d stuck joint(s) slip as the inputs change", fi->time, released);
    }
    if (changed_out) *changed_out = changed;
    return 0;
}
