within ManipulatorDynamics.Components;
model JointFriction "Joint friction: viscous + Coulomb with static break-away (stick-slip) or smooth (tanh)"
  parameter Boolean stickSlip = true "true: stick-slip mode logic; false: smooth tanh friction";
  parameter ManipulatorDynamics.Records.FrictionParameters friction "Friction coefficients";
  input Real w "Joint velocity";
  Real a "Joint acceleration (the chain's qdd_i)";
  Real tau "Friction torque, on the left of tau = M qdd + V + G + tau_f (dissipates tau * w >= 0)";
  Real sa "Path parameter: the reaction torque while stuck, the acceleration while sliding";
  Integer mode(start = 0, fixed = true) "1: forward, 0: stuck, -1: backward";
  Boolean locked "The joint is stuck";
protected
  Real level "Coulomb level with the Stribeck curve";
equation
  level = if friction.stribeckVelocity > 0 then friction.coulomb + (friction.static - friction.coulomb)*
    exp(-(w/friction.stribeckVelocity)^2) else friction.coulomb;
  locked = stickSlip and pre(mode) == 0;
  // structure-invariant: sa is the reaction while stuck, the acceleration while sliding
  tau = if not stickSlip then friction.viscous*w + tanh(w/friction.smoothVelocity)*level
        elseif locked then sa else friction.viscous*w + pre(mode)*level;
  a = if locked then 0 else sa;
  // forward / stuck / backward, breaking away at the static coefficient (as the MSL's friction elements)
  when {locked and sa > friction.static, locked and sa < -friction.static, pre(mode) == 1 and w < 0,
        pre(mode) == -1 and w > 0} then
    mode = if pre(mode) == 0 then (if sa > 0 then 1 else -1) else 0;
  end when;
  annotation (Documentation(info="<html><p>tau_f = c_v w + sgn(w) (c_d + (c_s - c_d) exp(-(w/v_s)^2))
while sliding (the sign is the mode's), the torque balance while stuck (a = 0) up to the static
coefficient. The smooth variant replaces sgn by tanh(w/v_eps). Give <code>w</code> and bind
<code>a</code> to the joint's acceleration.</p></html>"));
end JointFriction;
