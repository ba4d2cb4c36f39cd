within ManipulatorDynamics.Records;
record LinkParameters "Mass, centre of mass and inertia of a link, in its link frame"
  ManipulatorDynamics.SIunits.Mass mass = 1 "Link mass";
  ManipulatorDynamics.SIunits.Length com[3] = {0, 0, 0} "Centre of mass in the link frame";
  ManipulatorDynamics.SIunits.Inertia inertia[6] = {0, 0, 0, 0, 0, 0}
    "Ixx Iyy Izz Ixy Ixz Iyz about the COM, link axes (tensor entries, URDF sign)";
  annotation (Documentation(info="<html><p>Link inertial parameters.</p></html>"));
end LinkParameters;
