within ManipulatorDynamics.Functions;
function rnea "Inverse dynamics by the recursive Newton-Euler algorithm (lecture)"
  input Integer n;
  input Real dh[n, 4];
  input Boolean prismatic[n];
  input Boolean modified[n];
  input Real mass[n];
  input Real com[n, 3] "COM in link frame i";
  input Real inertia[n, 6] "Ixx Iyy Izz Ixy Ixz Iyz about the COM, link axes";
  input Real armature[n];
  input Real gravity[3] "Gravity vector; enters as the base acceleration -gravity";
  input Real q[n];
  input Real qd[n];
  input Real qdd[n];
  output Real tau[n] "tau = M(q) qdd + V(q, qd) + G(q)";
protected
  Real R[n, 3, 3] "^{i-1}R_i";
  Real P[n, 3] "^{i-1}P_i";
  Real F[n, 3] "inertia force F_i = m a_Ci, at the COM";
  Real N[n, 3] "inertia torque N_i = I w' + w x I w, plus P_C x F";
  Real Rpost[3, 3];
  Real ppost[3];
  Real Rprev[3, 3];
  Real pprev[3];
  Real Rpre[3, 3];
  Real ppre[3];
  Real c[3];
  Real Ic[3, 3];
  Real w[3];
  Real dw[3];
  Real dv[3];
  Real wi[3];
  Real dwi[3];
  Real dvi[3];
  Real dvc[3];
  Real f[3];
  Real nn[3];
  Real fi[3];
  Real ni[3];
  Real z[3] = {0, 0, 1};
  Integer i;
algorithm
  tau := zeros(n);
  R := zeros(n, 3, 3);
  P := zeros(n, 3);
  F := zeros(n, 3);
  N := zeros(n, 3);
  Rprev := identity(3);
  pprev := zeros(3);
  w := zeros(3);
  dw := zeros(3);
  dv := -gravity;
  for k in 1:n loop
    // the joint moves about/along z of the body frame B_k = Pre_k Motion(q_k); link frame k = B_k Post_k
    Rpre := if modified[k] then rotX(dh[k, 1])*rotZ(dh[k, 4]) else rotZ(dh[k, 4]);
    ppre := if modified[k] then {dh[k, 2], -sin(dh[k, 1])*dh[k, 3], cos(dh[k, 1])*dh[k, 3]} else {0, 0, dh[k, 3]};
    Rpost := if modified[k] then identity(3) else rotX(dh[k, 1]);
    ppost := if modified[k] then zeros(3) else {dh[k, 2], 0, 0};
    R[k, :, :] := Rprev*Rpre*(if prismatic[k] then identity(3) else rotZ(q[k]));
    P[k, :] := Rprev*ppre + pprev + (if prismatic[k] then Rprev*Rpre*z*q[k] else zeros(3));
    Rprev := Rpost;
    pprev := ppost;
    c := Rpost*com[k, :] + ppost;
    Ic := Rpost*[inertia[k, 1], inertia[k, 4], inertia[k, 5]; inertia[k, 4], inertia[k, 2], inertia[k, 6];
      inertia[k, 5], inertia[k, 6], inertia[k, 3]]*transpose(Rpost);
    // outward: w, w', v' (Craig's propagation)
    wi := transpose(R[k, :, :])*w;
    dwi := transpose(R[k, :, :])*dw;
    dvi := transpose(R[k, :, :])*(dv + cross(dw, P[k, :]) + cross(w, cross(w, P[k, :])));
    dvi := if prismatic[k] then dvi + 2*cross(wi, z*qd[k]) + z*qdd[k] else dvi;
    dwi := if prismatic[k] then dwi else dwi + cross(wi, z*qd[k]) + z*qdd[k];
    wi := if prismatic[k] then wi else wi + z*qd[k];
    w := wi;
    dw := dwi;
    dv := dvi;
    dvc := dv + cross(dw, c) + cross(w, cross(w, c));
    F[k, :] := mass[k]*dvc;
    N[k, :] := Ic*dw + cross(w, Ic*w) + cross(c, F[k, :]);
  end for;
  // inward: f_i = R f_{i+1} + F_i, n_i = N_i + R n_{i+1} + P_{i+1} x R f_{i+1}
  f := zeros(3);
  nn := zeros(3);
  fi := zeros(3);
  ni := zeros(3);
  for k in 1:n loop
    i := n - k + 1;
    fi := R[min(i + 1, n), :, :]*f;
    ni := R[min(i + 1, n), :, :]*nn + cross(P[min(i + 1, n), :], fi);
    f := fi + F[i, :];
    nn := ni + N[i, :];
    tau[i] := (if prismatic[i] then f[3] else nn[3]) + armature[i]*qdd[i];
  end for;
  annotation (Documentation(info="<html><p>Outward: w, w', v', v'_C; F = m v'_C, N = I w' + w x I w;
inward: f, n; tau_i = n_i . z (revolute) or f_i . z (prismatic). Gravity enters as the base
acceleration.</p></html>"));
end rnea;
