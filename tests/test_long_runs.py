"""Long runs, short versions (`make soak` runs the long ones: tests/soak.py): instantiate -> simulate ->
reset -> simulate -> free cycles in the project's C master keep every result bitwise and the resident
memory flat, valgrind's memcheck finds nothing, and four instances in four threads give the serial
results bitwise."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from harness.robots.presets import preset
from tests.test_locale import run_master

SANITIZED = "libasan" in os.environ.get("LD_PRELOAD", "")  # make test-asan: its quarantine holds memory


def rss_series(stdout: str) -> dict[int, int]:
    return {int(c): int(k) for _, c, k in (ln.split() for ln in stdout.splitlines() if ln.startswith("rss "))}


@pytest.mark.skipif(SANITIZED, reason="AddressSanitizer keeps freed memory in quarantine")
@pytest.mark.parametrize("version", [2, 3])
def test_cycles_give_the_first_result_bitwise_and_keep_memory_flat(fmus, tmp_path, version):
    robot = preset("rp")
    p = run_master(fmus.get(robot, version), tmp_path, version, robot.n, "--stop", "0.05", "--cycles", "600",
                   "--rss-every", "100")  # fmt: skip
    rss = rss_series(p.stdout)
    assert sorted(rss) == [100, 200, 300, 400, 500, 600]
    assert rss[600] - rss[200] <= 1024, rss  # KiB, after the warm-up


@pytest.mark.skipif(SANITIZED or shutil.which("valgrind") is None, reason="valgrind (apt-get install valgrind), "
                    "not over a sanitized build")  # fmt: skip
@pytest.mark.parametrize("version", [2, 3])
def test_valgrind_memcheck_finds_no_error_and_no_leak(fmus, tmp_path, version):
    robot = preset("rr")
    p = run_master(fmus.get(robot, version), tmp_path, version, robot.n, "--stop", "0.02", "--cycles", "10")
    cmd = ["valgrind", "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect",
           "--show-leak-kinds=definite,indirect", "--quiet"]  # fmt: skip
    master_cmd = p.args
    v = subprocess.run(cmd + master_cmd, capture_output=True, text=True, timeout=600)
    assert v.returncode == 0, v.stderr[-3000:]
    assert v.stdout.split("\n")[-2:] == p.stdout.split("\n")[-2:]  # the same results under valgrind


@pytest.mark.parametrize("version", [2, 3])
def test_four_instances_in_four_threads_give_the_serial_result_bitwise(fmus, tmp_path, version):
    robot = preset("puma560")
    p = run_master(fmus.get(robot, version), tmp_path, version, robot.n, "--stop", "0.2", "--threads", "4",
                   "--cycles", "2")  # fmt: skip
    assert "threads 4 agree bitwise" in p.stdout
