within ManipulatorDynamics.Functions;
function rotX "Rotation about x"
  input Real angle;
  output Real R[3, 3];
algorithm
  R := [1, 0, 0; 0, cos(angle), -sin(angle); 0, sin(angle), cos(angle)];
  annotation (Documentation(info="<html><p>Rx(angle).</p></html>"));
end rotX;
