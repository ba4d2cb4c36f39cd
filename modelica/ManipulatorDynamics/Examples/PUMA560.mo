within ManipulatorDynamics.Examples;
model PUMA560 "PUMA 560 (classic DH), Armstrong-Khatib-Burdick parameters as in Corke's Robotics Toolbox"
  constant Real pi = 3.141592653589793;
  parameter Real G[6] = {-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686} "gear ratios";
  parameter Real Jm[6] = {200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6} "motor inertias";
  ManipulatorDynamics.SerialChain chain(n = 6, modified = fill(false, 6),
    dh = [pi/2, 0, 0, 0; 0, 0.4318, 0, 0; -pi/2, 0.0203, 0.15005, 0; pi/2, 0, 0.4318, 0; -pi/2, 0, 0, 0;
      0, 0, 0, 0],
    mass = {1.0, 17.4, 4.8, 0.82, 0.34, 0.09},
    com = [0, 0, 0; -0.3638, 0.006, 0.2275; -0.0203, -0.0141, 0.070; 0, 0.019, 0; 0, 0, 0; 0, 0, 0.032],
    inertia = [0.175, 0.35, 0.175, 0, 0, 0; 0.13, 0.524, 0.539, 0, 0, 0; 0.066, 0.086, 0.020, 0, 0, 0;
      1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0; 0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0; 0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0],
    armature = {Jm[i]*G[i]^2 for i in 1:6}, gravity = {0, 0, -9.81}, q0 = {0, pi/4, -pi, 0, pi/4, 0},
    friction(each viscous = 0));
  annotation (experiment(StopTime = 1), Documentation(info="<html><p>The PUMA 560 falling from the
nominal pose under gravity (joints unpowered). Parameters as the harness's puma560 preset: link 1
given 1 kg and Ixx = Izz = 0.175 on its joint axis, link 3's Izz raised to 0.020 (triangle
inequality).</p></html>"));
end PUMA560;
