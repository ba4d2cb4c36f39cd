within ManipulatorDynamics;
package SIunits "SI units of the library (declared here: no dependency on the MSL)"
  type Angle = Real(final quantity="Angle", final unit="rad", displayUnit="deg");
  type AngularVelocity = Real(final quantity="AngularVelocity", final unit="rad/s");
  type AngularAcceleration = Real(final quantity="AngularAcceleration", final unit="rad/s2");
  type Torque = Real(final quantity="Torque", final unit="N.m");
  type Position = Real(final quantity="Length", final unit="m");
  type Velocity = Real(final quantity="Velocity", final unit="m/s");
  type Acceleration = Real(final quantity="Acceleration", final unit="m/s2");
  type Force = Real(final quantity="Force", final unit="N");
  type Length = Real(final quantity="Length", final unit="m");
  type Mass = Real(final quantity="Mass", final unit="kg", min=0);
  type Inertia = Real(final quantity="MomentOfInertia", final unit="kg.m2");
  type Energy = Real(final quantity="Energy", final unit="J");
  annotation (Documentation(info="<html><p>SI types used by the library.</p></html>"));
end SIunits;
