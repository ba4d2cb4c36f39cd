within ManipulatorDynamics.Examples;
model RP "The lecture's RP arm: a revolute joint, then a prismatic joint along the arm"
  parameter Real l1 = 0.5;
  parameter Real m1 = 1;
  parameter Real m2 = 1;
  parameter Real izz1 = 0.1;
  parameter Real izz2 = 0.05;
  parameter Real g = 9.81;
  parameter Real tau1 = 6;
  parameter Real f2 = 9;
  parameter Integer frictionModel = 0 "0 none, 1 smooth, 2 stick-slip";
  parameter Real viscous = 0;
  parameter Real coulomb = 0;
  parameter Real static = 0;
  parameter Real smoothVelocity = 1e-3;
  constant Real pi = 3.141592653589793;
  ManipulatorDynamics.SerialChain chain(n = 2, dh = [0, 0, 0, -pi/2; -pi/2, 0, 0, 0], prismatic = {false, true},
    mass = {m1, m2}, com = [0, l1, 0; 0, 0, 0], inertia = [izz1, izz1, izz1, 0, 0, 0; izz2, izz2, izz2, 0, 0, 0],
    gravity = {0, -g, 0}, q0 = {0, 0.5}, frictionModel = frictionModel,
    friction(each viscous = viscous, each coulomb = coulomb, each static = static,
      each smoothVelocity = smoothVelocity));
  ConstantTorque source1(tau = tau1);
  ConstantForce source2(f = f2);
equation
  connect(source1.flange, chain.flange[1]);
  connect(source2.flange, chain.tflange[2]);
  annotation (experiment(StopTime = 2), Documentation(info="<html><p>Lecture, Example: an RP
manipulator. theta1 has the offset -pi/2 and alpha1 = -pi/2, so that the arm points along
(cos q1, sin q1) and z2 along the arm.</p></html>"));
end RP;
