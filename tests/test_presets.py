"""Robot presets and robot files against published values, and the FMU binary's dependencies."""

from __future__ import annotations

import os
import subprocess
import zipfile

import numpy as np
import pytest

from harness import Dynamics
from harness.robots.dh_table import DHTableError, load_dh_table
from harness.robots.presets import puma560, rr


def test_puma560_gravity_load_matches_the_robotics_toolbox():
    """Corke's Robotics Toolbox prints p560.gravload(qn) = [0 31.6399 6.0351 0 0.0283 0] for the
    Armstrong-Khatib-Burdick parameters at the nominal pose qn."""
    robot = puma560()
    G = Dynamics(robot).gravity(robot.q0)
    np.testing.assert_allclose(G, [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0], atol=6e-5)


def test_dh_table_file_equals_the_same_robot_built_in_python(tmp_path):
    toml = tmp_path / "rr.toml"
    toml.write_text("""
name = "rr_table"
convention = "mdh"
gravity = [0, -9.81, 0]
tool = { xyz = [1.0, 0, 0] }
[[joint]]
mass = 1.0
com = [1.0, 0, 0]
[[joint]]
a = 1.0
mass = 1.0
com = [1.0, 0, 0]
friction = { viscous = 0.1, coulomb = 0.2, static = 0.3 }
""")
    yaml = tmp_path / "rr.yaml"
    yaml.write_text("""
name: rr_yaml
convention: mdh
gravity: [0, -9.81, 0]
tool: {xyz: [1.0, 0, 0]}
joint:
  - {mass: 1.0, com: [1.0, 0, 0]}
  - {a: 1.0, mass: 1.0, com: [1.0, 0, 0]}
""")
    q, qd, qdd = np.array([0.3, -0.7]), np.array([0.5, 1.0]), np.array([1.0, -2.0])
    want = Dynamics(rr()).rnea(q, qd, qdd)
    for path in (toml, yaml):
        np.testing.assert_allclose(Dynamics(load_dh_table(path)).rnea(q, qd, qdd), want, rtol=1e-14)
    assert load_dh_table(toml).joints[1].friction.static == 0.3
    bad = tmp_path / "bad.toml"
    bad.write_text('convention = "dh"\n[[joint]]\nmas = 1.0\n')
    with pytest.raises(DHTableError, match=r"joint 1: unknown keys \['mas'\]"):
        load_dh_table(bad)


@pytest.mark.skipif("libasan" in os.environ.get("LD_PRELOAD", ""), reason="the sanitizer build links its runtimes")
@pytest.mark.parametrize("version", [2, 3])
def test_fmu_binary_needs_only_system_libraries(fmus, version, tmp_path):
    """SUNDIALS is linked in: the .so inside the FMU needs only libc and libm."""
    with zipfile.ZipFile(fmus.get(rr(), version)) as z:
        so = next(n for n in z.namelist() if n.endswith(".so"))
        z.extract(so, tmp_path)
    out = subprocess.run(["readelf", "-d", str(tmp_path / so)], capture_output=True, text=True, check=True).stdout
    needed = {line.split("[")[1].rstrip("]") for line in out.splitlines() if "(NEEDED)" in line}
    assert needed <= {"libc.so.6", "libm.so.6"}, needed
