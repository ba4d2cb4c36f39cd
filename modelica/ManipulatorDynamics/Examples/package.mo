within ManipulatorDynamics;
package Examples "The lecture's RR and RP arms and the PUMA 560"
  annotation (Documentation(info="<html><p>Example systems: a SerialChain driven by constant joint
torques through its flanges.</p></html>"));
end Examples;
