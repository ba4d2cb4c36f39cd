"""The FMU and the harness in a host whose locale writes numbers with a decimal comma.

GUI importers call setlocale(LC_ALL, "") at start-up; on a German system the C library's
strtod and printf then read and write "0,5". The FMU must read its robot.txt, print its
messages and describe its variables in the C locale all the same, and leave the host's
locale (in every thread) alone. The reference is the same run in the C locale: bitwise.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from harness.core import library_path
from harness.robots.presets import preset
from harness.robots.robot import Robot
from tests.conftest import ur5_urdf

GERMAN = "de_DE.UTF-8"
MISSING = (
    f"the {GERMAN} locale is not installed: apt-get install locales && localedef -i de_DE -f UTF-8 {GERMAN} "
    "(make deps does both as root)"
)


@pytest.fixture(scope="module")
def german() -> str:
    """The German locale's name, after checking in a child process that it exists and uses a comma."""
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import locale; locale.setlocale(locale.LC_ALL, {GERMAN!r});print(locale.localeconv()['decimal_point'])",
        ],
        capture_output=True,
        text=True,
    )
    if probe.returncode != 0:
        pytest.skip(MISSING)
    assert probe.stdout.strip() == ",", "the test needs a locale with a decimal comma"
    return GERMAN


def master() -> Path:
    exe = library_path().parent / "fmu_master"
    if not exe.exists():
        pytest.skip(f"{exe} not built: run `make build`")
    return exe


def unpack(fmu: Path, dest: Path) -> tuple[Path, dict[str, int], str]:
    """Extract an FMU; its binary, value references by name, and GUID / instantiation token."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    md = read_model_description(str(fmu))
    version = 2 if md.fmiVersion.startswith("2") else 3
    ident = md.coSimulation.modelIdentifier
    platform = "linux64" if version == 2 else "x86_64-linux"
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return dest / "binaries" / platform / f"{ident}.so", vrs, md.guid if version == 2 else md.instantiationToken


def run_master(fmu: Path, tmp: Path, version: int, n: int, *extra: str, check: bool = True):
    lib, vrs, token = unpack(fmu, tmp)
    tau = [a for i in range(n) for a in ("--set", f"{vrs[f'tau[{i + 1}]']}={0.3 * (-1) ** i * (i + 1)}")]
    outs = [vrs[f"{base}[{i + 1}]"] for base in ("q", "qd") for i in range(n)]
    cmd = [
        str(master()),
        "--fmi",
        str(version),
        "--binary",
        str(lib),
        "--resources",
        str(tmp / "resources"),
        "--token",
        token,
        "--stop",
        "1",
        "--step",
        "0.001",
        "--tolerance",
        "1e-8",
        *tau,
        "--get",
        ",".join(map(str, outs)),
        *extra,
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def bits(stdout: str) -> dict[str, str]:
    return dict(ln.split() for ln in stdout.splitlines() if ln.startswith(tuple("0123456789")))


def urdf_robot() -> Robot:
    from harness.robots.urdf import load_urdf

    return load_urdf(ur5_urdf())


ROBOTS = {"rr": lambda: preset("rr"), "panda": lambda: preset("panda"), "ur5": urdf_robot}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_c_master_under_a_german_locale_gives_the_c_locale_result_bitwise(fmus, german, tmp_path, name, version):
    robot = ROBOTS[name]()
    fmu = fmus.get(robot, version)
    c_run = run_master(fmu, tmp_path / "c", version, robot.n)
    de_run = run_master(fmu, tmp_path / "de", version, robot.n, "--locale", german, "--check-thread-locale")
    assert bits(de_run.stdout) == bits(c_run.stdout)
    assert len(bits(c_run.stdout)) == 2 * robot.n
    # the host's locale is the host's, in its main thread and in a thread that ran beside the FMU
    assert "decimal_point kept" in de_run.stdout
    reads, changed = (int(w) for w in de_run.stdout.split("thread_locale_reads ")[1].split()[0:3:2])
    assert reads > 0 and changed == 0


def test_messages_print_numbers_with_a_point_in_a_german_host(fmus, german, tmp_path):
    robot = preset("rr")
    fmu = fmus.get(robot, 2)
    _, vrs, _ = unpack(fmu, tmp_path / "x")
    p = run_master(
        fmu, tmp_path / "y", 2, robot.n, "--locale", german, "--set", f"{vrs['link[1].mass']}=-0.5", check=False
    )
    assert p.returncode == 1
    assert "link[1].mass = -0.5: must be > 0" in p.stderr, p.stderr


FMPY_RUN = """
import json, locale, sys
import numpy as np
if sys.argv[1] != "C":
    locale.setlocale(locale.LC_ALL, sys.argv[1])
    assert locale.localeconv()["decimal_point"] == ","
from fmpy import simulate_fmu
r = simulate_fmu(sys.argv[2], stop_time=0.5, output_interval=0.001, relative_tolerance=1e-8,
                 start_values={"tau[1]": 0.4, "tau[2]": -0.25, "q0[1]": 0.3},
                 output=["q[1]", "q[2]", "qd[1]", "qd[2]"])
print(json.dumps({k: np.asarray(r[k]).tobytes().hex() for k in ("q[1]", "q[2]", "qd[1]", "qd[2]")}))
"""


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_in_a_german_python_process_gives_the_same_results_bitwise(fmus, german, version):
    fmu = fmus.get(preset("rr"), version)

    def run(loc: str) -> dict[str, str]:
        p = subprocess.run([sys.executable, "-c", FMPY_RUN, loc, str(fmu)], capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.splitlines()[-1])

    assert run(german) == run("C")


HARNESS_RUN = """
import locale, sys
if sys.argv[1] != "C":
    locale.setlocale(locale.LC_ALL, sys.argv[1])
from harness.cli import main
out = sys.argv[2]
assert main(["build", "panda", "-o", out + "/panda.fmu", "--fmi", "3"]) == 0
assert main(["build", "rr", "-o", out + "/rr.fmu"]) == 0
assert main(["simulate", "rr", "--stop-time", "0.5", "--step", "0.001", "--input", "sine:1.5:0.7",
             "--out", out + "/rr.mcap", "--quiet"]) == 0
"""


def test_manip_build_and_simulate_in_a_german_python_process_are_bitwise_the_same(german, tmp_path):
    from harness.log.load import load

    for loc in ("C", german):
        (tmp_path / loc).mkdir()
        p = subprocess.run(
            [sys.executable, "-c", HARNESS_RUN, loc, str(tmp_path / loc)], capture_output=True, text=True, timeout=600
        )
        assert p.returncode == 0, p.stderr
    for name in ("panda.fmu", "rr.fmu"):
        assert (tmp_path / german / name).read_bytes() == (tmp_path / "C" / name).read_bytes(), name
    c, de = load(tmp_path / "C" / "rr.mcap"), load(tmp_path / german / "rr.mcap")
    assert c.channels == de.channels and c.channels["/joint_states"] == 501
    for ch in c.frames:
        a, b = c.frames[ch].to_numpy(), de.frames[ch].to_numpy()
        assert a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(c.t, de.t)
