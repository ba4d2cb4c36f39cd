within ManipulatorDynamics;
package Records "Parameter records of links, joints and friction"
  annotation (Documentation(info="<html><p>Parameter records.</p></html>"));
end Records;
