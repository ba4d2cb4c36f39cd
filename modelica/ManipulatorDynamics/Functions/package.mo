within ManipulatorDynamics;
package Functions "Kinematics and dynamics of a serial chain, from the sources' equations"
  annotation (Documentation(info="<html><p>A_n (thesis eq. 2.3/2.4 and Craig), T_i = A_1...A_i
(eq. 2.7), the recursive Newton-Euler algorithm (lecture), M(q) column by column, V + G, and the
energies. Joint i is described by row i of <code>dh</code> = {alpha, a, d, theta} and the flags
<code>prismatic[i]</code> and <code>modified[i]</code> (true: Craig's modified DH, alpha and a are
alpha_{i-1} and a_{i-1}; false: classic DH).</p></html>"));
end Functions;
