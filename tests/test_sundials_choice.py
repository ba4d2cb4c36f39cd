"""Which SUNDIALS the build takes (tools/sundials.sh choose): the system's where it can serve, one the
user names where it can serve, and otherwise the pinned 7.1.1 built from source, with one line
saying why. CMake itself refuses what cannot serve (an MPI-enabled SUNDIALS 7, one older than 6)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from harness.fmu.build import fmi_headers

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "sundials.sh"
PINNED = str(ROOT / "build-sundials" / "host" / "install")


def fake_prefix(root: Path, version: str, mpi: bool) -> Path:
    (root / "include" / "sundials").mkdir(parents=True)
    (root / "include" / "cvode").mkdir()
    (root / "lib").mkdir()
    (root / "include" / "cvode" / "cvode.h").write_text("/* a stand-in */\n")
    (root / "lib" / "libsundials_cvode.a").write_bytes(b"!<arch>\n")
    (root / "include" / "sundials" / "sundials_config.h").write_text(
        f'#define SUNDIALS_VERSION "{version}"\n#define SUNDIALS_MPI_ENABLED {int(mpi)}\n'
    )
    return root


def choose(*args: str) -> tuple[str, str]:
    p = subprocess.run([str(SCRIPT), "choose", *args], capture_output=True, text=True, check=True)
    return p.stdout.strip(), p.stderr.strip()


def test_an_mpi_enabled_sundials_7_is_skipped_for_the_pinned_build_with_the_reason(tmp_path):
    prefix, why = choose(str(fake_prefix(tmp_path / "mpi", "7.1.1", mpi=True)))
    assert prefix == PINNED
    assert "built with MPI" in why and "7.1.1 built from its pinned source" in why
    assert len(why.splitlines()) == 2


def test_a_sundials_older_than_6_is_skipped(tmp_path):
    prefix, why = choose(str(fake_prefix(tmp_path / "old", "5.8.0", mpi=False)))
    assert prefix == PINNED and "older than 6" in why


def test_a_good_install_the_user_names_wins(tmp_path):
    good = fake_prefix(tmp_path / "good", "7.1.1", mpi=False)
    prefix, why = choose(str(good))
    assert prefix == str(good) and why == f"SUNDIALS: 7.1.1 from {good} (given)"
    six = fake_prefix(tmp_path / "six", "6.4.1", mpi=True)  # 6.x with MPI needs no libmpi
    assert choose(str(six))[0] == str(six)


def test_the_choice_without_a_prefix_is_the_systems_where_it_serves():
    cfg = Path("/usr/include/sundials/sundials_config.h")
    prefix, why = choose()
    if cfg.exists() and '"6.' in cfg.read_text() and list(Path("/usr/lib").rglob("libsundials_cvode.a")):
        assert prefix == "" and why.startswith("SUNDIALS: the system's 6.")
    else:
        assert prefix == PINNED and "skipping the system's" in why


REFUSED = [("7.1.1", True, "built with MPI"), ("5.8.0", False, "older than 6")]


@pytest.mark.parametrize(("version", "mpi", "message"), REFUSED)
def test_cmake_refuses_a_sundials_that_cannot_serve(tmp_path, version, mpi, message):
    prefix = fake_prefix(tmp_path / "prefix", version, mpi)
    p = subprocess.run(
        ["cmake", "-S", str(ROOT / "fmu_src"), "-B", str(tmp_path / "build"), "-DMANIP_FMU_ONLY=ON",
         f"-DFMI_HEADERS_DIR={fmi_headers()}", f"-DSUNDIALS_ROOT={prefix}"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert p.returncode != 0 and message in " ".join(p.stderr.split()), p.stderr
