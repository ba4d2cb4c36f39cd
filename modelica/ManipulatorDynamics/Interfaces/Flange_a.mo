within ManipulatorDynamics.Interfaces;
connector Flange_a "Rotational flange (as Modelica.Mechanics.Rotational.Interfaces.Flange_a)"
  ManipulatorDynamics.SIunits.Angle phi "Absolute rotation angle of the flange";
  flow ManipulatorDynamics.SIunits.Torque tau "Cut torque in the flange";
  annotation (Documentation(info="<html><p>Rotational flange: phi and flow tau.</p></html>"));
end Flange_a;
