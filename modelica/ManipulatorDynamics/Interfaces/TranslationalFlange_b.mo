within ManipulatorDynamics.Interfaces;
connector TranslationalFlange_b "Translational flange (as Modelica.Mechanics.Translational.Interfaces.Flange_b)"
  ManipulatorDynamics.SIunits.Position s "Absolute position of the flange";
  flow ManipulatorDynamics.SIunits.Force f "Cut force in the flange";
  annotation (Documentation(info="<html><p>Translational flange: s and flow f.</p></html>"));
end TranslationalFlange_b;
