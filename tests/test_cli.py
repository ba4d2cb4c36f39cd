"""The command line: a bad value is one line, `manip: error: ...` naming the argument and what it
must be, with exit status 2 and no traceback; a closed output pipe ends quietly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "recordings" / "rr_falling_stick_slip.mcap"

BAD = [
    (["simulate", "rr", "--stop-time", "-1"], "--stop-time: -1 must be a finite number of seconds > 0"),
    (["simulate", "rr", "--stop-time", "inf"], "--stop-time: inf must be"),
    (["simulate", "rr", "--stop-time", "nan"], "--stop-time: nan must be"),
    (["simulate", "rr", "--step", "0"], "--step: 0 must be"),
    (["simulate", "rr", "--step", "-0.001"], "--step: -0.001 must be"),
    (["simulate", "rr", "--step", "ten"], "--step: 'ten' is not a number"),
    (["simulate", "rr", "--step", "10", "--stop-time", "1"], "--step 10 is longer than --stop-time 1"),
    (["simulate", "rr", "--stop-time", "1.0005"], "is not a whole number of --step 0.001 steps"),
    (["simulate", "rr", "--tolerance", "2"], "--tolerance: 2 must be below 1"),
    (["simulate", "rr", "--tolerance", "0"], "--tolerance: 0 must be a finite number > 0"),
    (["simulate", "rr", "--pose-rate", "-1"], "--pose-rate must be"),
    (["simulate", "rr", "--fmi", "4"], "argument --fmi: invalid choice"),
    (["simulate", "no-such-robot"], "no-such-robot"),
    (["build", "rr", "-o", "x.fmu", "--platform", "vax"], "unknown platform 'vax'"),
    (["build", "rr"], "the following arguments are required: -o/--output"),
    (["info", "no-such.mcap"], "no such file"),
    (["info", str(ROOT)], "is a directory"),
    (["replay", str(LOG), "rr", "--out", "x.mcap", "--interpolate", "cubic"], "invalid choice: 'cubic'"),
    (["dynamics", "rr", "--q", "1 2 3"], "--q needs 2 values, got 3"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_a_bad_invocation_is_one_line_and_exit_status_2(tmp_path, args, message):
    p = subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True, cwd=tmp_path,
                       timeout=120)  # fmt: skip
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert len(lines) == 1 and lines[0].startswith("manip: error: "), p.stderr
    assert message in lines[0] and "Traceback" not in p.stderr
    assert list(tmp_path.iterdir()) == [], "nothing is written"


@pytest.mark.parametrize("buffered", [True, False])
def test_a_closed_output_pipe_ends_quietly(buffered):
    """Buffered (a pipe's default: the write fails at the final flush) and unbuffered (PYTHONUNBUFFERED)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if not buffered:
        env["PYTHONUNBUFFERED"] = "1"
    p = subprocess.Popen([sys.executable, "-m", "harness.cli", "info", str(LOG)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env)  # fmt: skip
    p.stdout.close()  # the reader went away before the first line, as `| head -0` does
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert p.returncode in (0, 1)
