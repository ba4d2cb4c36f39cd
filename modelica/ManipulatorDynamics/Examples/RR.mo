within ManipulatorDynamics.Examples;
model RR "The lecture's RR arm: point masses at l1 X1 and l2 X2, gravity along -Y0"
  parameter Real l1 = 1;
  parameter Real l2 = 1;
  parameter Real m1 = 1;
  parameter Real m2 = 1;
  parameter Real g = 9.81;
  parameter Real tau1 = 3;
  parameter Real tau2 = -1;
  parameter Integer frictionModel = 0 "0 none, 1 smooth, 2 stick-slip";
  parameter Real viscous = 0;
  parameter Real coulomb = 0;
  parameter Real static = 0;
  parameter Real smoothVelocity = 1e-3;
  ManipulatorDynamics.SerialChain chain(n = 2, dh = [0, 0, 0, 0; 0, l1, 0, 0], mass = {m1, m2},
    com = [l1, 0, 0; l2, 0, 0], gravity = {0, -g, 0}, frictionModel = frictionModel,
    friction(each viscous = viscous, each coulomb = coulomb, each static = static,
      each smoothVelocity = smoothVelocity));
  ConstantTorque source1(tau = tau1);
  ConstantTorque source2(tau = tau2);
equation
  connect(source1.flange, chain.flange[1]);
  connect(source2.flange, chain.flange[2]);
  annotation (experiment(StopTime = 2), Documentation(info="<html><p>Lecture, Example: a RR
manipulator (Craig's modified DH).</p></html>"));
end RR;
