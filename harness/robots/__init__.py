"""The robot description: ``robot`` (joints, links, friction), ``presets`` (the lecture's RR and RP
arms, PUMA 560, Panda), ``urdf`` and ``dh_table`` (parsers), ``resolve`` (a command-line robot
argument to a Robot), ``urdf_export`` (a URDF with simple geometry for robots given as DH tables)."""
