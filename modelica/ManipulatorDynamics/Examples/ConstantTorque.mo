within ManipulatorDynamics.Examples;
model ConstantTorque "Applies a constant torque to a rotational flange (sign as the MSL's torque sources)"
  parameter ManipulatorDynamics.SIunits.Torque tau = 0;
  ManipulatorDynamics.Interfaces.Flange_b flange;
equation
  flange.tau = -tau;
  annotation (Documentation(info="<html><p>Torque source.</p></html>"));
end ConstantTorque;
