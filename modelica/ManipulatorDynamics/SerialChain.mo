within ManipulatorDynamics;
model SerialChain "A serial manipulator of n revolute or prismatic joints in DH form, driven through flanges"
  parameter Integer n = 2 "Number of joints";
  parameter Real dh[n, 4] "Per joint: alpha, a, d, theta (Craig's alpha_{i-1}, a_{i-1} when modified)";
  parameter Boolean prismatic[n] = fill(false, n);
  parameter Boolean modified[n] = fill(true, n) "true: Craig's modified DH, false: classic DH";
  parameter ManipulatorDynamics.SIunits.Mass mass[n];
  parameter ManipulatorDynamics.SIunits.Length com[n, 3] = zeros(n, 3) "COM in link frame i";
  parameter Real inertia[n, 6] = zeros(n, 6) "Ixx Iyy Izz Ixy Ixz Iyz about the COM";
  parameter Real armature[n] = zeros(n);
  parameter Real gravity[3] = {0, 0, -9.81};
  parameter Integer frictionModel = 0 "0: none, 1: smooth, 2: stick-slip";
  parameter ManipulatorDynamics.Records.FrictionParameters friction[n] "Per-joint friction";
  parameter Real q0[n] = zeros(n);
  parameter Real qd0[n] = zeros(n);
  ManipulatorDynamics.Interfaces.Flange_a flange[n] "Rotational flanges (revolute joints; phi = 0 otherwise)";
  ManipulatorDynamics.Interfaces.TranslationalFlange_a tflange[n] "Translational flanges (prismatic joints)";
  Real q[n](start = q0, each fixed = true) "Joint positions";
  Real qd[n](start = qd0, each fixed = true) "Joint velocities";
  Real qdd[n] "Joint accelerations";
  Real tau[n] "Applied joint torques/forces (from the flanges)";
  Real tauFriction[n] "Joint friction (tau = M qdd + V + G + tauFriction)";
  Real M[n, n] "Mass matrix";
  Real h[n] "V + G";
  ManipulatorDynamics.SIunits.Energy kinetic;
  ManipulatorDynamics.SIunits.Energy potential;
  ManipulatorDynamics.Components.JointFriction jointFriction[n](
    each stickSlip = frictionModel == 2, friction = friction);
equation
  for i in 1:n loop
    flange[i].phi = if prismatic[i] then 0 else q[i];
    tflange[i].s = if prismatic[i] then q[i] else 0;
    tau[i] = if prismatic[i] then tflange[i].f else flange[i].tau;
    jointFriction[i].w = qd[i];
    jointFriction[i].a = qdd[i];
    tauFriction[i] = if frictionModel == 0 then 0 else jointFriction[i].tau;
  end for;
  M = Functions.massMatrix(n, dh, prismatic, modified, mass, com, inertia, armature, q);
  h = Functions.rnea(n, dh, prismatic, modified, mass, com, inertia, armature, gravity, q, qd, zeros(n));
  der(q) = qd;
  der(qd) = qdd;
  M*qdd = tau - h - tauFriction;
  kinetic = Functions.kineticEnergy(n, M, qd);
  potential = Functions.potentialEnergy(n, dh, prismatic, modified, mass, com, gravity, q);
  annotation (Documentation(info="<html><p>Forward dynamics M(q) qdd = tau - V - G - tau_f, with
M and V + G from the Newton-Euler functions. Drive each joint through its flange: the flange's cut
torque (force) is the joint torque; connect an MSL torque source, or
<code>ManipulatorDynamics.Examples</code>' constant ones.</p></html>"));
end SerialChain;
