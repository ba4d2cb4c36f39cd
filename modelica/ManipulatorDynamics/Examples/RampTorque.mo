within ManipulatorDynamics.Examples;
model RampTorque "Applies tau = rate * time to a rotational flange"
  parameter Real rate = 1 "N.m/s";
  ManipulatorDynamics.Interfaces.Flange_b flange;
equation
  flange.tau = -rate*time;
  annotation (Documentation(info="<html><p>A torque ramp.</p></html>"));
end RampTorque;
