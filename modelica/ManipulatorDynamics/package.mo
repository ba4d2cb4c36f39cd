within;
package ManipulatorDynamics "Serial-manipulator dynamics: DH kinematics, Newton-Euler, energies, joint friction"
  annotation (Documentation(info="<html>
<p>The manipulator model of the manip-dynamics FMU as Modelica equations: Craig's modified
Denavit-Hartenberg kinematics (A_i, T_i), the recursive Newton-Euler algorithm of the lecture
(outward velocities and accelerations, inward forces and torques) giving M(q), V(q, qd) and G(q),
the kinetic and potential energies, and joint friction (viscous, Coulomb with distinct static and
dynamic coefficients, stick-slip mode logic or a smooth tanh variant).</p>
<p>The library does not use the Modelica Standard Library. Its flange connectors have the shape of
MSL's Rotational and Translational flanges (phi/s and flow tau/f), so they connect to MSL
components. SI units are declared in <code>ManipulatorDynamics.SIunits</code>.</p>
</html>"), version="0.1.0");
end ManipulatorDynamics;
