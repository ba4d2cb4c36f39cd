within ManipulatorDynamics;
package Interfaces "Flange connectors, shaped like the MSL's Rotational and Translational flanges"
  annotation (Documentation(info="<html><p>Connectors of the joints: angle and cut torque
(revolute), position and cut force (prismatic).</p></html>"));
end Interfaces;
