"""One FMU for every platform: the x86_64 Linux, aarch64 Linux and x86_64 Windows binaries and the
sources, each run by the project's own C master (fmu_src/master) on its platform (qemu-aarch64,
wine), against the x86_64 Linux binary's result.

The reference tolerance is 1e-12: a libm whose last bits differ (msvcrt's sin and cos against
glibc's) can flip one of CVODE's step-size decisions, which at the default tolerance 1e-6 moves q by
up to about the tolerance; at 1e-12 every binary agrees to 1e-9 (aarch64, with the same glibc and no
fused multiply-adds, bitwise).

These tests exercise the cross-built binaries and the sources, which do not change with the host's
sanitizer or SUNDIALS builds, so they run once (in the plain pytest pass, MANIP_CORE_LIB unset).
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from harness.core import library_path
from harness.fmu.build import build_fmu
from harness.fmu.platforms import PLATFORMS, cross_dir
from harness.robots.presets import preset

pytestmark = pytest.mark.skipif(
    bool(os.environ.get("MANIP_CORE_LIB")), reason="the cross binaries and sources are tested in the plain pass"
)
TOL, STOP, H = 1e-12, 1.0, 1e-3
TAU = {7: [3.0, -3.0, 1.5, -1.5, 0.3, -0.3, 0.03]}  # N m: the Panda's, smaller toward its light wrist
EMULATOR = {"aarch64-linux": ["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"], "x86_64-windows": ["wine"]}


def winpath(p: Path) -> str:
    return "Z:" + str(p).replace("/", "\\")


def run(fmu_dir: Path, version: int, platform: str, n: int, *extra: str, binary: Path | None = None) -> np.ndarray:
    """q and qd after STOP s of constant torques, through the C master built for ``platform``."""
    md = read_model_description(str(fmu_dir))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    ident = md.coSimulation.modelIdentifier
    p = PLATFORMS[platform]
    lib = binary or fmu_dir / "binaries" / p.folder(version) / f"{ident}{p.suffix}"
    res = fmu_dir / "resources"
    if platform == "x86_64-linux":
        master, paths = [str(library_path().parent / "fmu_master")], (str(lib), str(res))
    elif platform == "aarch64-linux":
        master, paths = [*EMULATOR[platform], str(cross_dir() / platform / "fmu_master")], (str(lib), str(res))
    else:
        master = [*EMULATOR[platform], str(cross_dir() / platform / "fmu_master.exe")]
        paths = (winpath(lib), winpath(res))
    token = md.guid if version == 2 else md.instantiationToken
    tau = TAU.get(n, [0.4 * (-1) ** i for i in range(n)])
    taus = [a for i in range(n) for a in ("--set", f"{vrs[f'tau[{i + 1}]']}={tau[i]}")]
    if n == 7:  # the Panda hangs from the ceiling near q = 0 (joint 4's range ends at -0.0698) and swings
        taus += ["--set", f"{vrs['gravity[3]']}=9.81"]
        taus += [a for i in range(n) for a in ("--set", f"{vrs[f'q0[{i + 1}]']}={-0.1 if i == 3 else 0}")]
    outs = ",".join(str(vrs[f"{b}[{i + 1}]"]) for b in ("q", "qd") for i in range(n))
    res_dir = paths[1] + ("\\" if "wine" in master else "")
    cmd = [*master, "--fmi", str(version), "--binary", paths[0], "--resources", res_dir, "--token", token,
           "--stop", str(STOP), "--step", str(H), "--tolerance", str(TOL), *taus, "--get", outs, *extra]
    env = {**os.environ, "WINEDEBUG": "-all", "WINEPREFIX": str(cross_dir() / "wineprefix")}
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = [ln.split() for ln in r.stdout.replace("\r", "").splitlines() if ln[:1].isdigit()]
    return np.array([struct.unpack("<d", struct.pack("<Q", int(b, 16)))[0] for _, b in lines])


def needs(platform: str) -> None:
    tools = {"aarch64-linux": "qemu-aarch64", "x86_64-windows": "wine"}
    if platform in tools and shutil.which(tools[platform]) is None:
        pytest.skip(f"{tools[platform]} is not installed (apt-get install qemu-user wine64)")


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    cache: dict[tuple[str, int], Path] = {}

    def get(name: str, version: int) -> Path:
        if (name, version) not in cache:
            root = tmp_path_factory.mktemp(f"{name}{version}")
            fmu = build_fmu(preset(name), root / f"{name}.fmu", version)
            with zipfile.ZipFile(fmu) as z:
                z.extractall(root / "x")
            cache[name, version] = root / "x"
        return cache[name, version]

    return get


@pytest.mark.parametrize("platform", ["aarch64-linux", "x86_64-windows"])
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", ["rr", "panda"])
def test_each_platforms_binary_gives_the_x86_64_linux_result(unpacked, name, version, platform):
    needs(platform)
    x = unpacked(name, version)
    n = preset(name).n
    ref = run(x, version, "x86_64-linux", n)
    got = run(x, version, platform, n)
    assert ref.shape == (2 * n,) and np.all(np.isfinite(ref)) and np.abs(ref[:n]).max() > 1e-2  # the arm moved
    np.testing.assert_allclose(got[:n], ref[:n], rtol=0, atol=1e-9)  # q
    np.testing.assert_allclose(got[n:], ref[n:], rtol=0, atol=1e-7)  # qd


def test_the_windows_binary_in_a_german_host_gives_its_c_locale_result_bitwise(unpacked):
    """The host locale issue's Windows half: msvcrt's setlocale("German") gives a decimal comma."""
    needs("x86_64-windows")
    x = unpacked("rr", 2)
    c = run(x, 2, "x86_64-windows", 2)
    de = run(x, 2, "x86_64-windows", 2, "--locale", "German", "--check-thread-locale")
    np.testing.assert_array_equal(de, c)


@pytest.mark.parametrize("version", [2, 3])
def test_the_source_fmu_builds_from_its_build_description_alone_and_gives_the_same_result(tmp_path, version):
    """As an importer would: the binaries stripped, FMPy's CMake build from buildDescription.xml (FMI 3)
    or <SourceFiles> (FMI 2), with the C math library the build description names."""
    from fmpy.build import build_platform_binary

    fmu = build_fmu(preset("rr"), tmp_path / "rr.fmu", version)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "x")
    ref = run(tmp_path / "x", version, "x86_64-linux", 2)
    shutil.rmtree(tmp_path / "x" / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(tmp_path / "x", tmp_path / "build", cmake_options={"CMAKE_C_STANDARD_LIBRARIES": "-lm"})
    got = run(tmp_path / "x", version, "x86_64-linux", 2)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    lic = tmp_path / "x" / "documentation" / "licenses" / "SUNDIALS-LICENSE.txt"
    assert "BSD" in lic.read_text() or "Redistribution and use" in lic.read_text()


@pytest.mark.parametrize("version", [2, 3])
def test_multi_platform_fmus_validate_and_hold_every_binary(unpacked, version):
    x = unpacked("panda", version)
    folders = {p.folder(version) for p in PLATFORMS.values()}
    assert {d.name for d in (x / "binaries").iterdir()} == folders
    assert (x / "sources" / ("buildDescription.xml" if version == 3 else "instance.c")).exists()
    fmu = shutil.make_archive(str(x.parent / "again"), "zip", x)
    assert validate_fmu(fmu) == []


def test_the_binaries_are_self_contained():
    win = cross_dir() / "x86_64-windows" / "manip_fmi2.dll"
    arm = cross_dir() / "aarch64-linux" / "manip_fmi2.so"
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        pytest.skip("x86_64-w64-mingw32-objdump is not installed (apt-get install gcc-mingw-w64-x86-64)")
    dlls = [ln.split()[-1] for ln in subprocess.run([objdump, "-p", str(win)], capture_output=True, text=True,
            check=True).stdout.splitlines() if "DLL Name" in ln]  # fmt: skip
    assert sorted(d.lower() for d in dlls) == ["kernel32.dll", "msvcrt.dll"], dlls
    needed = [ln.split("[")[1].rstrip("]") for ln in subprocess.run(["readelf", "-d", str(arm)], capture_output=True,
              text=True, check=True).stdout.splitlines() if "NEEDED" in ln]  # fmt: skip
    assert sorted(needed) == ["libc.so.6", "libm.so.6"], needed


def test_an_unknown_platform_is_a_one_line_error_listing_the_known(tmp_path):
    p = subprocess.run([sys.executable, "-m", "harness.cli", "build", "rr", "-o", str(tmp_path / "x.fmu"),
                        "--platform", "x86_64-linux,risc-v"], capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "'risc-v'" in p.stderr and "aarch64-linux, x86_64-windows, source" in p.stderr
    assert not (tmp_path / "x.fmu").exists()


def test_a_missing_cross_toolchain_names_the_package_and_writes_nothing(tmp_path):
    env = {**os.environ, "MANIP_CROSS_DIR": str(tmp_path / "nothing")}
    p = subprocess.run([sys.executable, "-m", "harness.cli", "build", "rr", "-o", str(tmp_path / "x.fmu")],
                       capture_output=True, text=True, env=env)  # fmt: skip
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "gcc-aarch64-linux-gnu" in p.stderr
    assert list(tmp_path.iterdir()) == [], "no FMU, not even a part of one"
