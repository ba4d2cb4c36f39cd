within ManipulatorDynamics.Records;
record FrictionParameters "Joint friction: viscous, Coulomb (dynamic), static (break-away), Stribeck"
  Real viscous = 0 "c_v: tau_f = c_v qd + ...";
  Real coulomb = 0 "Dynamic (sliding) Coulomb coefficient";
  Real static = 0 "Static (break-away) coefficient, >= coulomb";
  Real stribeckVelocity = 0 "Stribeck velocity (0: no Stribeck curve)";
  Real smoothVelocity = 1e-3 "Velocity scale of the smooth (tanh) variant";
  annotation (Documentation(info="<html><p>tau_f = c_v qd + sgn(qd) (c_d + (c_s - c_d) exp(-(qd/v_s)^2)).</p></html>"));
end FrictionParameters;
