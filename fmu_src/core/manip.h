/*
 * manip.h: the manipulator dynamics core.
 *
 * A serial chain of n revolute or prismatic joints. Every routine takes a
 * model (no global state: each FMU instance owns one) and returns a status
 * code; on error the model's message (manip_error) says what went wrong.
 *
 * Conventions (see README "Conventions"):
 *  - matrices are row-major C arrays: M[i*n + j], J[r*n + j] (6 x n);
 *  - spatial rows are ordered [v; w]: linear first, as in Craig's J;
 *  - tau_friction follows the lecture: tau = M qdd + V + G + tau_f, so a
 *    joint's friction dissipates power tau_f * qd >= 0;
 *  - gravity is a vector (e.g. 0 0 -9.81); Newton-Euler enters it as the
 *    base acceleration a_0 = -gravity (lecture, "Inclusion of gravity").
 *
 * The model's pointer is not thread-safe (it owns scratch space); use one
 * model per thread.
 */
#ifndef MANIP_H
#define MANIP_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MANIP_MAX_DOF 256
#define MANIP_MSG_LEN 256

typedef enum {
    MANIP_OK = 0,
    MANIP_EINVAL = 1,     /* invalid model parameter or argument */
    MANIP_ENOMEM = 2,     /* allocation failed */
    MANIP_ESINGULAR = 3,  /* singular matrix (Jacobian, mass matrix) */
    MANIP_ESTATE = 4      /* model not finalized, or wrong call order */
} manip_status;

typedef enum { MANIP_REVOLUTE = 0, MANIP_PRISMATIC = 1 } manip_joint_type;

/* How the frame of joint/link i is given relative to frame i-1. */
typedef enum {
    MANIP_DH = 0,    /* classic DH (thesis eq. 2.3/2.4): A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha) */
    MANIP_MDH = 1,   /* Craig's modified DH: A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i) */
    MANIP_URDF = 2   /* URDF joint: A_i = Trans(xyz) Rot(rpy) Motion(axis, q) */
} manip_frame_kind;

typedef enum {
    MANIP_FRICTION_NONE = 0,
    MANIP_FRICTION_SMOOTH = 1,     /* tanh(qd / smooth_velocity) instead of sgn */
    MANIP_FRICTION_STICK_SLIP = 2  /* true stick-slip: see manip_stick_slip_solve */
} manip_friction_model;

/* Joint friction: tau_f = viscous*qd + sgn(qd)*(coulomb + (static-coulomb)*exp(-(qd/vs)^2)).
 * With stribeck_velocity == 0 the Stribeck term is off: coulomb while sliding,
 * static at rest (lecture: "theta_dot = 0: static; != 0: dynamic"). */
typedef struct {
    double viscous;            /* N m s/rad or N s/m, >= 0 */
    double coulomb;            /* dynamic (sliding) coefficient, >= 0 */
    double static_;            /* static (break-away) coefficient, >= coulomb */
    double stribeck_velocity;  /* vs > 0 enables the Stribeck curve, 0 disables it */
    double smooth_velocity;    /* velocity scale of the smooth (tanh) variant, > 0 */
} manip_friction;

typedef struct {
    int type;        /* manip_joint_type */
    int frame;       /* manip_frame_kind */
    /* DH / MDH constants. The joint variable adds to theta (revolute) or d (prismatic).
     * For MDH, a and alpha are Craig's a_{i-1}, alpha_{i-1}. */
    double a, alpha, d, theta;
    /* URDF constants: origin of the joint frame in the parent link frame, and axis. */
    double xyz[3], rpy[3], axis[3];
    double armature;  /* rotor inertia reflected to the joint, >= 0 */
    manip_friction friction;
    /* Hard stops and the actuator's limit (joint_limits.c). */
    double lower, upper;  /* stops: -inf / +inf where there is none; lower <= upper */
    double restitution;   /* e in [0, 1]: qd+ = -e qd- at an impact (0: plastic) */
    double effort_limit;  /* the actuator's torque or force is clipped to +-effort_limit (0 or +inf: none) */
} manip_joint;

typedef struct {
    double mass;        /* kg, > 0 */
    double com[3];      /* centre of mass in link frame i */
    double inertia[6];  /* Ixx Iyy Izz Ixy Ixz Iyz: tensor entries about the COM, link axes (URDF sign) */
} manip_link;

/* Internal body: the frame after the joint motion, with the motion axis along z. */
typedef struct {
    int type;
    double Rx[9], px[3];   /* fixed part of parent-body -> body at q = 0: ^{p}T = (Rx, px) Motion(q) */
    double Rpost[9], ppost[3]; /* body -> user frame i (DH: Tx(a)Rx(alpha); URDF: axis alignment) */
    double mass, com[3], mcom[3];
    double Ic[9];          /* inertia about the COM, body axes */
    double IO[9];          /* inertia about the body origin, Ic + m ((c.c) 1 - c c^T) */
    double armature;
    /* Rx as a signed permutation, where it is one (DH twists and URDF angles of 0, +-pi/2, pi; exact after
     * manip_finalize snaps entries within 1e-14 of 0 or +-1): row i holds perm_sign[i] at column perm[i]. */
    int is_perm, perm[3];
    double perm_sign[3];
} manip_body;

typedef struct manip_model {
    int n;
    manip_joint *joint;
    manip_link *link;
    double gravity[3];
    double tool_xyz[3], tool_rpy[3];  /* tool frame in link frame n */
    double payload_mass;              /* point mass at payload_com (tool frame) */
    double payload_com[3];

    /* Derived by manip_finalize; do not edit. */
    int finalized;
    manip_body *body;
    manip_link *eff_link;           /* links with the payload merged (user frames) */
    double Rtool[9], ptool[3];      /* tool frame in body frame n */
    double *work;                   /* scratch space, owned */
    size_t work_len;
    char error[MANIP_MSG_LEN];
} manip_model;

/* ---- model.c ---------------------------------------------------------- */
/* Allocate a model with n joints (1..MANIP_MAX_DOF). On failure returns NULL
 * and writes the reason into msg (if msg != NULL). Joints start as revolute
 * MDH with zero constants; links as unit point masses at the origin. */
manip_model *manip_create(int n, char *msg, size_t msglen);
void manip_free(manip_model *m);
/* Deep copy of a model (parameters and derived data). */
manip_model *manip_clone(const manip_model *m);
const char *manip_error(const manip_model *m);
/* Validate every parameter and build the internal bodies. Must be called after
 * any parameter change and before any dynamics routine. */
int manip_finalize(manip_model *m);

/* ---- kinematics.c ----------------------------------------------------- */
/* World transforms of the user frames 1..n (4x4 row-major each, T[16*i]) and of the tool. */
int manip_forward_kinematics(manip_model *m, const double *q, double *T, double *T_tool);
/* Geometric Jacobian of the tool frame origin, 6 x n, rows [v; w],
 * expressed in the base frame (local = 0) or in the tool frame (local = 1). */
int manip_jacobian(manip_model *m, const double *q, int local, double *J);
/* Jdot*qd of the same Jacobian: the tool's acceleration at qdd = 0 (6). */
int manip_jacobian_dot_qd(manip_model *m, const double *q, const double *qd, int local, double *Jdqd);
/* Tool pose: position (3) and unit quaternion (w, x, y, z) in the base frame. */
int manip_tool_pose(manip_model *m, const double *q, double *p, double *quat);
/* Poses of the user frames 1..n and of the tool: out[7 i] = x y z qw qx qy qz (n + 1 rows). */
int manip_link_poses(manip_model *m, const double *q, double *out);
/* manip_link_poses for `rows` configurations: row k of q starts at Q + k q_stride (a
 * column block of a wider table); out is rows x (n + 1) x 7. */
int manip_link_poses_rows(manip_model *m, int rows, const double *Q, long q_stride, double *out);

/* ---- rnea.c: recursive Newton-Euler ---------------------------------- */
/* tau = M(q) qdd + V(q, qd) + G(q) (armature included, no friction).
 * gravity_scale multiplies the gravity vector (1 for tau, 0 for no gravity). */
int manip_rnea(manip_model *m, const double *q, const double *qd, const double *qdd,
               double gravity_scale, double *tau);
int manip_gravity(manip_model *m, const double *q, double *G);
int manip_coriolis(manip_model *m, const double *q, const double *qd, double *V);
/* V + G in one pass (the bias of the forward dynamics). */
int manip_bias(manip_model *m, const double *q, const double *qd, double *h);

/* ---- rnea_derivatives.c / fd_derivatives.c: analytic partial derivatives ---- */
/* dtau/dq and dtau/dqd (n x n, row-major: [i n + j] = d tau_i / d x_j) of tau = RNEA(q, qd, qdd) with gravity;
 * dtau/dqdd is M (manip_mass_matrix). Either output may be NULL. */
int manip_rnea_derivatives(manip_model *m, const double *q, const double *qd, const double *qdd, double *dtau_dq,
                           double *dtau_dqd);
/* d(J^T w)/dq (n x n) of the joint torques of a tool wrench w = [f; n] fixed in the base frame. */
int manip_wrench_torque_derivative(manip_model *m, const double *q, const double *w, double *dq);
/* The forward dynamics of manip_constrained_solve, qdd = FD(q, qd, tau + J^T w) in a mode (stuck and at_limit
 * may be NULL: none locked; w may be NULL: no wrench), and its partial derivatives: dqdd/dq, dqdd/dqd,
 * dqdd/dtau (n x n) and dqdd/dw (n x 6). A locked joint's row is 0; the free joints F obey
 * M_FF dqdd_F = -(d ID / dx)_F with ID = RNEA + tau_f(qd) - tau - J^T w. Outputs other than qdd may be NULL. */
int manip_fd_derivatives(manip_model *m, const double *q, const double *qd, const double *tau, const double *w,
                         int friction_kind, const int *stuck, const int *at_limit, const double *dir, double *qdd,
                         double *dqdd_dq, double *dqdd_dqd, double *dqdd_dtau, double *dqdd_dw);

/* ---- crba.c: composite rigid body algorithm ---------------------------- */
int manip_mass_matrix(manip_model *m, const double *q, double *M);

/* ---- coriolis_matrices.c: configuration-space form --------------------- */
/* V = B(q)[qd qd] + C(q)[qd^2]: B is n x n(n-1)/2 (pairs (j,k), j<k, row-major
 * in lexicographic order), C is n x n. */
int manip_config_space(manip_model *m, const double *q, double *B, double *C);

/* ---- aba.c / fd_cholesky.c: forward dynamics --------------------------- */
/* qdd = M^-1 (tau - V - G). Armature included, friction not. */
int manip_aba(manip_model *m, const double *q, const double *qd, const double *tau, double *qdd);
int manip_fd_cholesky(manip_model *m, const double *q, const double *qd, const double *tau, double *qdd);
/* ABA with the joints flagged in locked[] held at qdd_i = 0 (O(n)): qdd for the
 * free joints, and for each locked joint the torque tau_hold_i that holds it
 * (M qdd + V + G restricted to row i). tau_hold is left untouched at free joints. */
int manip_aba_locked(manip_model *m, const double *q, const double *qd, const double *tau, const int *locked,
                     double *qdd, double *tau_hold);
/* What a change dtau of the applied torque does at the q and locked set of the last manip_aba or
 * manip_aba_locked call on m: dqdd = M_FF^-1 dtau_F on the free joints (0 on the locked ones) and, where
 * dhold != NULL, the change of the locked joints' tau_hold, M_LF M_FF^-1 dtau_F (left untouched at free
 * joints). Both are affine in tau, so this is exact, by two O(n) passes over that call's articulated
 * inertias. q_factored and locked_factored (n each, may be NULL) receive that call's q and locked set.
 * MANIP_ESTATE when no call has succeeded since manip_finalize. */
int manip_aba_response(manip_model *m, const double *dtau, double *dqdd, double *dhold, double *q_factored,
                       int *locked_factored);

/* ---- lagrange.c: the thesis' trace formula (reference, O(n^4)) -------- */
/* D(q) (n x n), D_ijk (n x n x n, Dijk[(i*n + j)*n + k]) and D_i (n) of
 * eq. 2.39 with the pseudo-inertias J_i of eq. 2.21. Any output may be NULL.
 * h_i = sum_jk D_ijk qd_j qd_k. */
int manip_lagrange(manip_model *m, const double *q, double *D, double *Dijk, double *g);

/* ---- cartesian.c ------------------------------------------------------ */
/* Cartesian dynamics F = Mx Xdd + Vx + Gx for the task rows selected by
 * row_mask (bit r selects row r of [v; w]); the number of rows must equal n.
 * Returns MANIP_ESINGULAR at a singular pose. Mx is n x n. */
int manip_cartesian(manip_model *m, const double *q, const double *qd, int local,
                    unsigned row_mask, double *Mx, double *Vx, double *Gx);

/* ---- energy.c --------------------------------------------------------- */
int manip_energy(manip_model *m, const double *q, const double *qd,
                 double *kinetic, double *potential);

/* ---- friction.c ------------------------------------------------------- */
/* Friction torque of a sliding joint at velocity qd; dir (+1/-1) gives the
 * direction when qd == 0 (at break-away). */
double manip_friction_sliding(const manip_friction *f, double qd, double dir);
/* Friction of a joint sliding in direction dir (+1/-1) of its current mode: the
 * Coulomb sign is dir whatever the sign of qd (dir = 0: sgn(qd)). */
double manip_friction_mode(const manip_friction *f, double qd, double dir);
/* Smooth friction: sgn replaced by tanh(qd / smooth_velocity). */
double manip_friction_smooth(const manip_friction *f, double qd);
/* d tau_f / d qd of one joint's friction under model `kind` (manip_friction_model) in the sliding mode dir
 * (stick-slip; dir = 0: sgn(qd)): the slope of the law, within a mode. */
double manip_friction_slope(const manip_friction *f, int kind, double qd, double dir);
/* Friction torques for the model's joints under model `kind` (none/smooth);
 * for stick-slip use the solve below. */
int manip_friction_torques(manip_model *m, int kind, const double *qd, double *tau_f);

/* Stick-slip: given the stuck set (stuck[i] != 0 means qd_i = 0 and held),
 * solve  M qdd = tau - V - G - tau_f  with qdd_i = 0 for stuck joints and
 * tau_f from the friction law for sliding joints. dir[i] (+1/-1) is the sliding
 * direction of the current mode: it fixes the sign of the Coulomb term, so that
 * the right-hand side stays smooth within a mode; dir[i] = 0 (or dir = NULL)
 * uses sgn(qd_i). Returns qdd (n) and tau_f (n); for stuck joints tau_f is the
 * reaction from the torque balance. */
int manip_stick_slip_solve(manip_model *m, const double *q, const double *qd, const double *tau,
                           const int *stuck, const double *dir, double *qdd, double *tau_f);
/* Event indicators for CVODE's root finder: a sliding joint stops when
 * g_i = dir_i qd_i (positive while it slides its mode's way; dir_i = 0 or dir = NULL:
 * g_i = qd_i) crosses 0; a stuck joint breaks away when g_i = static_i - |tau_f_i|
 * crosses 0. */
void manip_stick_slip_indicators(const manip_model *m, const int *stuck, const double *dir, const double *qd,
                                 const double *tau_f, double *g);
/* Choose a consistent mode: joints with qd_i != 0 slide (dir_i = sgn qd_i); joints with qd_i == 0
 * start stuck and the most violated one (|tau_f| > static) is released, in the
 * direction of its reaction, until all stuck joints hold. Writes stuck, dir,
 * qdd, tau_f. Returns the number of joints released via *released (may be NULL). */
int manip_stick_slip_modes(manip_model *m, const double *q, const double *qd, const double *tau,
                           int *stuck, double *dir, double *qdd, double *tau_f, int *released);

/* ---- joint_limits.c: hard stops (unilateral constraints with impacts) ----- */
/* The actuator's torque clipped to +-effort_limit (0 or +inf: unchanged). */
double manip_clip_effort(const manip_joint *J, double tau);
/* M qdd = tau - V - G - tau_f + tau_limit with the locked joints (stuck[i] by friction, or at_limit[i] = -1/+1
 * resting on the lower/upper stop) held at qdd_i = 0. Free joints get the friction of `friction_kind`
 * (manip_friction_model; stick-slip: the Coulomb sign of dir, as manip_stick_slip_solve). A stuck joint's
 * reaction is its friction tau_f_i; a joint on a stop has tau_f_i = 0 and the stop's reaction tau_limit_i
 * (valid while it pushes the joint off the stop: -at_limit_i tau_limit_i >= 0). tau_limit is 0 elsewhere
 * and may be NULL; at_limit may be NULL (no joint on a stop). */
int manip_constrained_solve(manip_model *m, const double *q, const double *qd, const double *tau, int friction_kind,
                            const int *stuck, const int *at_limit, const double *dir, double *qdd, double *tau_f,
                            double *tau_limit);
/* The impact of the joints in contact with a stop (contact[i] = -1 lower, +1 upper, 0 free): joint impulses
 * p (n, 0 off the active set A) with  M (qd+ - qd-) = p,  qd+_i = -e_i qd-_i on A (0 for a joint on A that
 * did not move into its stop), and every impulse pushing
 * off its stop (contact_i p_i <= 0). A starts as the joints moving into their stops and those resting on them;
 * a joint whose impulse would pull it onto its stop leaves A, and a joint in contact left moving into its stop
 * joins it (an active-set solve of the impact's complementarity problem: at most 2 n + 2 solves). Writes qd+
 * (qd_plus, may alias qd_minus) and p (may be NULL). */
int manip_limit_impact(manip_model *m, const double *q, const double *qd_minus, const int *contact, const double *e,
                       double *qd_plus, double *impulse);

#ifdef __cplusplus
}
#endif
#endif
