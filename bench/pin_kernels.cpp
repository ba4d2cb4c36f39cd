// pin_kernels.cpp: Pinocchio's rnea, crba and aba timed in C++, header-only,
// on a model read from stdin (written by bench/kernels.py from the same
// pinocchio.Model the Python side uses). Prints "rnea crba aba rnea_derivatives aba_derivatives" ns per
// call, then two norms of the first state's results.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

using namespace pinocchio;

int main() {
  int n, iters, nstates;
  std::cin >> n >> iters >> nstates;
  Model model;
  for (int i = 0; i < n; ++i) {
    int parent; std::string type; double ax[3], R[9], p[3], m, c[3], I[6], arm;
    std::cin >> parent >> type;
    for (double &v : ax) std::cin >> v;
    for (double &v : R) std::cin >> v;
    for (double &v : p) std::cin >> v;
    std::cin >> m; for (double &v : c) std::cin >> v; for (double &v : I) std::cin >> v;
    std::cin >> arm;
    Eigen::Matrix3d Rm; Rm << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
    SE3 placement(Rm, Eigen::Vector3d(p[0], p[1], p[2]));
    Eigen::Vector3d axis(ax[0], ax[1], ax[2]);
    JointIndex jid;
    if (type == "RX") jid = model.addJoint(parent, JointModelRX(), placement, "j" + std::to_string(i));
    else if (type == "RY") jid = model.addJoint(parent, JointModelRY(), placement, "j" + std::to_string(i));
    else if (type == "RZ") jid = model.addJoint(parent, JointModelRZ(), placement, "j" + std::to_string(i));
    else if (type == "PX") jid = model.addJoint(parent, JointModelPX(), placement, "j" + std::to_string(i));
    else if (type == "PY") jid = model.addJoint(parent, JointModelPY(), placement, "j" + std::to_string(i));
    else if (type == "PZ") jid = model.addJoint(parent, JointModelPZ(), placement, "j" + std::to_string(i));
    else if (type == "RU") jid = model.addJoint(parent, JointModelRevoluteUnaligned(axis), placement, "j" + std::to_string(i));
    else jid = model.addJoint(parent, JointModelPrismaticUnaligned(axis), placement, "j" + std::to_string(i));
    Eigen::Matrix3d In; In << I[0], I[1], I[3], I[1], I[2], I[4], I[3], I[4], I[5];
    model.appendBodyToJoint(jid, Inertia(m, Eigen::Vector3d(c[0], c[1], c[2]), In), SE3::Identity());
    model.armature[i] = arm;
  }
  double g[3]; std::cin >> g[0] >> g[1] >> g[2];
  model.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
  std::vector<Eigen::VectorXd> Q, V, A, T;
  for (int s = 0; s < nstates; ++s) {
    Eigen::VectorXd q(n), v(n), a(n), t(n);
    for (int i = 0; i < n; ++i) std::cin >> q[i];
    for (int i = 0; i < n; ++i) std::cin >> v[i];
    for (int i = 0; i < n; ++i) std::cin >> a[i];
    for (int i = 0; i < n; ++i) std::cin >> t[i];
    Q.push_back(q); V.push_back(v); A.push_back(a); T.push_back(t);
  }
  Data data(model);
  double sink = 0;
  auto timeit = [&](auto &&fn) {  // best of 5 batches, against machine noise
    const int batch = iters / 5 + 1;
    for (int k = 0; k < batch; ++k) fn(k % nstates);  // warm-up
    double best = -1;
    for (int b = 0; b < 5; ++b) {
      auto t0 = std::chrono::steady_clock::now();
      for (int k = 0; k < batch; ++k) fn(k % nstates);
      auto t1 = std::chrono::steady_clock::now();
      double t = std::chrono::duration<double, std::nano>(t1 - t0).count() / batch;
      if (best < 0 || t < best) best = t;
    }
    return best;
  };
  double t_rnea = timeit([&](int s) { sink += rnea(model, data, Q[s], V[s], A[s])[0]; });
  double t_crba = timeit([&](int s) { sink += crba(model, data, Q[s])(0, 0); });
  double t_aba = timeit([&](int s) { sink += aba(model, data, Q[s], V[s], T[s])[0]; });
  double t_drnea = timeit([&](int s) { computeRNEADerivatives(model, data, Q[s], V[s], A[s]); sink += data.dtau_dq(0, 0); });
  double t_daba = timeit([&](int s) { computeABADerivatives(model, data, Q[s], V[s], T[s]); sink += data.ddq_dq(0, 0); });
  // first state's results, to check that both sides ran the same model
  Eigen::VectorXd tau0 = rnea(model, data, Q[0], V[0], A[0]);
  Eigen::VectorXd qdd0 = aba(model, data, Q[0], V[0], T[0]);
  std::printf("%.3f %.3f %.3f %.3f %.3f %.17g %.17g %g\n", t_rnea, t_crba, t_aba, t_drnea, t_daba, tau0.norm(),
              qdd0.norm(), sink * 0);
  return 0;
}
