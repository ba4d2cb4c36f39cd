within ManipulatorDynamics;
package Components "Joint components"
  annotation (Documentation(info="<html><p>Passive joint elements.</p></html>"));
end Components;
