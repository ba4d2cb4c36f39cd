within ManipulatorDynamics.Functions;
function massMatrix "M(q), column j = rnea(q, 0, e_j) without gravity"
  input Integer n;
  input Real dh[n, 4];
  input Boolean prismatic[n];
  input Boolean modified[n];
  input Real mass[n];
  input Real com[n, 3];
  input Real inertia[n, 6];
  input Real armature[n];
  input Real q[n];
  output Real M[n, n];
algorithm
  M := zeros(n, n);
  for j in 1:n loop
    M[:, j] := rnea(n, dh, prismatic, modified, mass, com, inertia, armature, zeros(3), q, zeros(n), identity(n)[:, j]);
  end for;
  annotation (Documentation(info="<html><p>The mass matrix from n Newton-Euler passes.</p></html>"));
end massMatrix;
