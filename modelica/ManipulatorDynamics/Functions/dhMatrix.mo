within ManipulatorDynamics.Functions;
function dhMatrix "A_i: the homogeneous transform of link frame i in link frame i-1"
  input Real dh[4] "alpha, a, d, theta (constants)";
  input Boolean prismatic;
  input Boolean modified "true: Craig's modified DH; false: classic DH (thesis eq. 2.3/2.4)";
  input Real q "joint variable";
  output Real A[4, 4];
protected
  Real theta;
  Real d;
  Real ca;
  Real sa;
  Real ct;
  Real st;
algorithm
  theta := dh[4] + (if prismatic then 0 else q);
  d := dh[3] + (if prismatic then q else 0);
  ca := cos(dh[1]);
  sa := sin(dh[1]);
  ct := cos(theta);
  st := sin(theta);
  A := if modified then [ct, -st, 0, dh[2]; st*ca, ct*ca, -sa, -sa*d; st*sa, ct*sa, ca, ca*d; 0, 0, 0, 1]
       else [ct, -st*ca, st*sa, dh[2]*ct; st, ct*ca, -ct*sa, dh[2]*st; 0, sa, ca, d; 0, 0, 0, 1];
  annotation (Documentation(info="<html><p>Classic: Rz(theta) Tz(d) Tx(a) Rx(alpha) (eq. 2.3/2.4);
modified: Rx(alpha) Tx(a) Rz(theta) Tz(d).</p></html>"));
end dhMatrix;
