within ManipulatorDynamics.Functions;
function kineticEnergy "k = 1/2 qd' M(q) qd (lecture, Lagrangian formulation)"
  input Integer n;
  input Real M[n, n];
  input Real qd[n];
  output Real k;
algorithm
  k := 0.5*qd*M*qd;
  annotation (Documentation(info="<html><p>Kinetic energy.</p></html>"));
end kineticEnergy;
