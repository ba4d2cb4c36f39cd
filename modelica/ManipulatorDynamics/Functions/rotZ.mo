within ManipulatorDynamics.Functions;
function rotZ "Rotation about z"
  input Real angle;
  output Real R[3, 3];
algorithm
  R := [cos(angle), -sin(angle), 0; sin(angle), cos(angle), 0; 0, 0, 1];
  annotation (Documentation(info="<html><p>Rz(angle).</p></html>"));
end rotZ;
