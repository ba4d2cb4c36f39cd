// pin_cvode.cpp: the strongest peer of the FMU on bench/fmu_sim.py's motions: Pinocchio's ABA in C++
// (header-only, -O3) integrated by the same CVODE (the system's SUNDIALS: BDF, or Adams with the argument
// "adams", dense direct Newton, its own difference-quotient Jacobian) at the same tolerances, with the torques
// held over each communication step as an importer holds them (CVodeSetStopTime at every step, no
// re-initialization). Friction is the smooth law of the same parameters (tanh in place of the stick-slip
// modes: Pinocchio has no stick-slip).
//
// stdin: the model as bench/kernels.py dumps it (first line "n iters nstates" with iters = nstates = 0),
// then "stop h rtol atol", the amplitudes (n), q0 (n), and "viscous coulomb static stribeck smooth".
// stdout: "wall S steps N rhs N rhs_jac N jac_evals N q1 V".
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

using namespace pinocchio;

struct Problem {
  Model model;
  Data *data = nullptr;
  int n = 0;
  Eigen::VectorXd tau, q, v, tf;
  double viscous, coulomb, stat, stribeck, smooth;
};

static int rhs(sunrealtype, N_Vector y, N_Vector ydot, void *user) {
  Problem &p = *static_cast<Problem *>(user);
  const double *x = N_VGetArrayPointer(y);
  double *dx = N_VGetArrayPointer(ydot);
  for (int i = 0; i < p.n; ++i) {
    p.q[i] = x[i];
    p.v[i] = x[p.n + i];
    const double r = p.v[i] / p.stribeck;
    const double level = p.coulomb + (p.stat - p.coulomb) * std::exp(-r * r);
    p.tf[i] = p.tau[i] - (p.viscous * p.v[i] + std::tanh(p.v[i] / p.smooth) * level);
  }
  const Eigen::VectorXd &a = aba(p.model, *p.data, p.q, p.v, p.tf);
  for (int i = 0; i < p.n; ++i) {
    dx[i] = x[p.n + i];
    dx[p.n + i] = a[i];
  }
  return 0;
}

int main(int argc, char **argv) {
  const bool adams = argc > 1 && std::string(argv[1]) == "adams";
  int n, iters, nstates;
  std::cin >> n >> iters >> nstates;
  Problem p;
  Model &model = p.model;
  for (int i = 0; i < n; ++i) {  // the joint lines of bench/kernels.py's dump_model
    int parent; std::string type; double ax[3], R[9], t[3], m, c[3], I[6], arm;
    std::cin >> parent >> type;
    for (double &x : ax) std::cin >> x;
    for (double &x : R) std::cin >> x;
    for (double &x : t) std::cin >> x;
    std::cin >> m; for (double &x : c) std::cin >> x; for (double &x : I) std::cin >> x;
    std::cin >> arm;
    Eigen::Matrix3d Rm; Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
    SE3 placement(Rm, Eigen::Vector3d(t[0], t[1], t[2]));
    Eigen::Vector3d axis(ax[0], ax[1], ax[2]);
    const std::string nm = "j" + std::to_string(i);
    JointIndex jid;
    if (type == "RX") jid = model.addJoint(parent, JointModelRX(), placement, nm);
    else if (type == "RY") jid = model.addJoint(parent, JointModelRY(), placement, nm);
    else if (type == "RZ") jid = model.addJoint(parent, JointModelRZ(), placement, nm);
    else if (type == "PX") jid = model.addJoint(parent, JointModelPX(), placement, nm);
    else if (type == "PY") jid = model.addJoint(parent, JointModelPY(), placement, nm);
    else if (type == "PZ") jid = model.addJoint(parent, JointModelPZ(), placement, nm);
    else if (type == "RU") jid = model.addJoint(parent, JointModelRevoluteUnaligned(axis), placement, nm);
    else jid = model.addJoint(parent, JointModelPrismaticUnaligned(axis), placement, nm);
    Eigen::Matrix3d In; In << I[0], I[1], I[3], I[1], I[2], I[4], I[3], I[4], I[5];
    model.appendBodyToJoint(jid, Inertia(m, Eigen::Vector3d(c[0], c[1], c[2]), In), SE3::Identity());
    model.armature[i] = arm;
  }
  double g[3]; std::cin >> g[0] >> g[1] >> g[2];
  model.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
  double stop, h, rtol, atol;
  std::cin >> stop >> h >> rtol >> atol;
  std::vector<double> amp(n), q0(n);
  for (double &x : amp) std::cin >> x;
  for (double &x : q0) std::cin >> x;
  std::cin >> p.viscous >> p.coulomb >> p.stat >> p.stribeck >> p.smooth;
  if (!std::cin) { std::fprintf(stderr, "pin_cvode: bad input\n"); return 2; }
  Data data(model);
  p.data = &data;
  p.n = n;
  p.tau = p.q = p.v = p.tf = Eigen::VectorXd::Zero(n);

  auto t0 = std::chrono::steady_clock::now();
  SUNContext ctx;
#if SUNDIALS_VERSION_MAJOR >= 7
  if (SUNContext_Create(SUN_COMM_NULL, &ctx)) return 1;
#else
  if (SUNContext_Create(NULL, &ctx)) return 1;
#endif
  N_Vector y = N_VNew_Serial(2 * n, ctx);
  double *x = N_VGetArrayPointer(y);
  for (int i = 0; i < n; ++i) { x[i] = q0[i]; x[n + i] = 0.0; }
  void *mem = CVodeCreate(adams ? CV_ADAMS : CV_BDF, ctx);
  SUNMatrix A = SUNDenseMatrix(2 * n, 2 * n, ctx);
  SUNLinearSolver LS = SUNLinSol_Dense(y, A, ctx);
  if (!mem || !A || !LS || CVodeInit(mem, rhs, 0.0, y) || CVodeSetUserData(mem, &p) ||
      CVodeSStolerances(mem, rtol, atol) || CVodeSetLinearSolver(mem, LS, A) || CVodeSetMaxNumSteps(mem, 100000)) {
    std::fprintf(stderr, "pin_cvode: CVODE setup failed\n");
    return 1;
  }
  const long steps = std::lround(stop / h);
  double t = 0.0;
  for (long k = 0; k < steps; ++k) {
    for (int i = 0; i < n; ++i) p.tau[i] = amp[i] * std::sin(2.0 * t + 0.7 * i);  // held over [t, t + h]
    const double t_end = t + h;
    sunrealtype tret;
    if (CVodeSetStopTime(mem, t_end) || CVode(mem, t_end, y, &tret, CV_NORMAL) < 0) {
      std::fprintf(stderr, "pin_cvode: CVODE failed at t = %g\n", t);
      return 1;
    }
    t = t_end;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  long nst, nfe, nfeLS, nje;
  CVodeGetNumSteps(mem, &nst);
  CVodeGetNumRhsEvals(mem, &nfe);
  CVodeGetNumLinRhsEvals(mem, &nfeLS);
  CVodeGetNumJacEvals(mem, &nje);
  std::printf("wall %.6f steps %ld rhs %ld rhs_jac %ld jac_evals %ld q1 %.12g\n", wall, nst, nfe, nfeLS, nje, x[0]);
  CVodeFree(&mem);
  SUNLinSolFree(LS);
  SUNMatDestroy(A);
  N_VDestroy(y);
  SUNContext_Free(&ctx);
  return 0;
}
