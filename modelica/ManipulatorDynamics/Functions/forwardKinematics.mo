within ManipulatorDynamics.Functions;
function forwardKinematics "T_n = A_1 A_2 ... A_n (thesis eq. 2.7)"
  input Integer n;
  input Real dh[n, 4];
  input Boolean prismatic[n];
  input Boolean modified[n];
  input Real q[n];
  output Real T[4, 4] "Link frame n in the base frame";
algorithm
  T := identity(4);
  for i in 1:n loop
    T := T*dhMatrix(dh[i, :], prismatic[i], modified[i], q[i]);
  end for;
  annotation (Documentation(info="<html><p>Kinematic equations, eq. 2.7.</p></html>"));
end forwardKinematics;
