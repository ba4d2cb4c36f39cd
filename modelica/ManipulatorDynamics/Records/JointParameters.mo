within ManipulatorDynamics.Records;
record JointParameters "Craig's modified DH parameters of a joint, and its rotor inertia"
  Boolean prismatic = false "true: prismatic joint (q adds to d), false: revolute (q adds to theta)";
  ManipulatorDynamics.SIunits.Angle alpha = 0 "alpha_{i-1}";
  ManipulatorDynamics.SIunits.Length a = 0 "a_{i-1}";
  ManipulatorDynamics.SIunits.Length d = 0 "d_i (offset for prismatic joints)";
  ManipulatorDynamics.SIunits.Angle theta = 0 "theta_i (offset for revolute joints)";
  Real armature = 0 "Rotor inertia reflected to the joint (kg.m2 or kg)";
  annotation (Documentation(info="<html><p>A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i).</p></html>"));
end JointParameters;
