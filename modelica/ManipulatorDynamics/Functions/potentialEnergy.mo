within ManipulatorDynamics.Functions;
function potentialEnergy "u = -sum m_i g' p_Ci (lecture; thesis eq. 2.24)"
  input Integer n;
  input Real dh[n, 4];
  input Boolean prismatic[n];
  input Boolean modified[n];
  input Real mass[n];
  input Real com[n, 3];
  input Real gravity[3];
  input Real q[n];
  output Real u;
protected
  Real T[4, 4];
algorithm
  u := 0;
  T := identity(4);
  for i in 1:n loop
    T := T*dhMatrix(dh[i, :], prismatic[i], modified[i], q[i]);
    u := u - mass[i]*(gravity*(T[1:3, 1:3]*com[i, :] + T[1:3, 4]));
  end for;
  annotation (Documentation(info="<html><p>Potential energy.</p></html>"));
end potentialEnergy;
