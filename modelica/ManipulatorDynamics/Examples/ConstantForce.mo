within ManipulatorDynamics.Examples;
model ConstantForce "Applies a constant force to a translational flange"
  parameter ManipulatorDynamics.SIunits.Force f = 0;
  ManipulatorDynamics.Interfaces.TranslationalFlange_b flange;
equation
  flange.f = -f;
  annotation (Documentation(info="<html><p>Force source.</p></html>"));
end ConstantForce;
