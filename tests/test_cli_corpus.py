"""A corpus of bad invocations of every `manip` subcommand, run in-process: each ends with exit status 2
and one line `manip: error: ...` naming the argument or file and what is wrong, with no traceback, and
nothing written (tests/test_cli.py runs a few of them as real processes)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]
LOG = str(ROOT / "recordings" / "rr_falling_stick_slip.mcap")

CORPUS: list[tuple[list[str], str]] = [
    # build: robots and outputs
    (["build", "nope.urdf", "-o", "x.fmu"], "'nope.urdf' does not exist"),
    (["build", "adir", "-o", "x.fmu"], "ROBOT must be a preset"),
    (["build", "bad.urdf", "-o", "x.fmu"], "no moving joint"),
    (["build", "bomb.urdf", "-o", "x.fmu"], "entities and external references are not read"),
    (["build", "nan.toml", "-o", "x.fmu"], "must be a finite number"),
    (["build", "rr", "-o", "adir"], "-o/--output: 'adir' must end in .fmu"),
    (["build", "rr", "-o", "adir.fmu"], "-o/--output: 'adir.fmu' is a directory"),
    (["build", "rr", "-o", "/proc/x.fmu"], "cannot write '/proc/x.fmu'"),
    (["build", "rr", "-o", "x.txt"], "must end in .fmu"),
    (["build", "rr", "-o", "x.fmu", "--lock", "j1"], "--lock expects JOINT=VALUE"),
    (["build", "two.urdf", "-o", "x.fmu", "--lock", "j1=abc"], "--lock j1: 'abc' is not a number"),
    (["build", "two.urdf", "-o", "x.fmu", "--lock", "j1=nan"], "--lock j1: nan must be a finite number"),
    (["build", "two.urdf", "-o", "x.fmu", "--lock", "j9=0"], "--lock names unknown joints: j9"),
    (["build", "two.urdf", "-o", "x.fmu", "--tip", "nowhere"], "--tip 'nowhere' is not a link"),
    (["build", "rr", "-o", "x.fmu", "--fmi", "1"], "argument --fmi: invalid choice"),
    (["build", "rr", "-o", "x.fmu", "--fmi", "two"], "argument --fmi: invalid int value"),
    (["build", "rr", "-o", "x.fmu", "--friction", "bogus"], "argument --friction: invalid choice"),
    (["build", "rr", "-o", "x.fmu", "--platform", ","], "unknown platform"),
    (["build", "rr", "-o", "x.fmu", "--platform", "x86_64-linux,vax"], "unknown platform 'vax'"),
    (["build", "rr"], "required: -o/--output"),
    (["build", "rr", "-o", "x.fmu", "--controller", "pid"], "argument --controller: invalid choice"),
    # ssp: the system package
    (["ssp", "rr", "-o", "x.fmu"], "-o/--output: 'x.fmu' must end in .ssp"),
    (["ssp", "rr", "-o", "x.ssp", "--controller", "pid"], "argument --controller: invalid choice"),
    (["ssp", "rr", "-o", "x.ssp", "--kp", "nan"], "--kp: nan must be a finite number"),
    (["ssp", "rr", "-o", "x.ssp", "--stop-time", "0"], "--stop-time must be a time > 0"),
    (["ssp", "rr", "-o", "x.ssp", "--set", "plant.kp[1]=1"], "must be arm.NAME=NUMBER or controller.NAME=NUMBER"),
    (["ssp", "rr", "-o", "x.ssp", "--set", "controller.kp[1]"], "--set expects NAME=VALUE"),
    (["ssp", "nope.urdf", "-o", "x.ssp"], "'nope.urdf' does not exist"),
    # simulate: numbers, inputs, parameters, outputs
    (["simulate", "rr", "--stop-time", "0"], "--stop-time: 0 must be"),
    (["simulate", "rr", "--stop-time=-inf"], "--stop-time: -inf must be"),
    (["simulate", "rr", "--stop-time", "1e308"], "steps: at most 1e+09"),
    (["simulate", "rr", "--step", "1e-300", "--stop-time", "1"], "steps: at most 1e+09"),
    (["simulate", "rr", "--step", "nan"], "--step: nan must be"),
    (["simulate", "rr", "--step", "0x1"], "--step: '0x1' is not a number"),
    (["simulate", "rr", "--tolerance", "nan"], "--tolerance: nan must be"),
    (["simulate", "rr", "--tolerance=-1e-6"], "--tolerance: -1e-6 must be"),
    (["simulate", "rr", "--pose-rate", "nan"], "--pose-rate must be"),
    (["simulate", "rr", "--pose-rate", "x"], "argument --pose-rate: invalid float value"),
    (["simulate", "rr", "--input", "bogus"], "unknown input profile 'bogus'"),
    (["simulate", "rr", "--input", "sine:x"], "sine amplitude: expected numbers"),
    (["simulate", "rr", "--input", "constant:nan"], "the values must be finite"),
    (["simulate", "rr", "--input", "constant:1,2,3"], "3 values for 2 joints"),
    (["simulate", "rr", "--input", "sine:1:inf"], "sine frequency: 'inf' must be a finite number"),
    (["simulate", "rr", "--input", "step:1"], "step needs step:T:VALUES"),
    (["simulate", "rr", "--input", "missing.csv"], "missing.csv does not exist"),
    (["simulate", "rr", "--input", "bad.csv"], "bad.csv: no column tau[2]"),
    (["simulate", "rr", "--set", "x"], "--set expects NAME=VALUE"),
    (["simulate", "rr", "--set", "link[1].mass=1,5"], "--set link[1].mass: '1,5' is neither a number"),
    (["simulate", "rr", "--set", "link[1].mass=nan"], "link[1].mass = nan: must be a finite number"),
    (["simulate", "rr", "--set", "link[1].mass=-1"], "link[1].mass = -1: must be > 0"),
    (["simulate", "rr", "--set", "nosuch=1"], "--set: nosuch is not a parameter of rr"),
    (["simulate", "rr", "--set", "friction_model=sticky"], "sticky"),
    (["simulate", "rr", "--out", "adir"], "--out: 'adir' is a directory"),
    (["simulate", "rr", "--out", "/proc/x.mcap"], "--out: cannot write '/proc/x.mcap'"),
    (["simulate", "rr", "--plot", "/proc/x.png"], "--plot: cannot write '/proc/x.png'"),
    (["simulate", "rr", "--plot", "adir"], "--plot: 'adir' is a directory"),
    (["simulate", "text.mcap"], "ROBOT must be a preset"),
    (["simulate", "nope.fmu"], "FMU 'nope.fmu' does not exist"),
    (["simulate", "notzip.fmu"], "is not an FMU built by `manip build`"),
    (["simulate", "rr", "--fmi", "3.0"], "argument --fmi: invalid int value"),
    # replay: logs, robots, outputs
    (["replay", "nope.mcap", "rr", "--out", "o.mcap"], "nope.mcap: no such file"),
    (["replay", "adir", "rr", "--out", "o.mcap"], "adir: is a directory"),
    (["replay", "text.mcap", "rr", "--out", "o.mcap"], "not an MCAP file"),
    (["replay", "empty.mcap", "rr", "--out", "o.mcap"], "an empty file"),
    (["replay", "cut.mcap", "rr", "--out", "o.mcap"], "truncated?"),
    (["replay", LOG, "panda", "--out", "o.mcap"], "do not match the robot's"),
    (["replay", LOG, "rp", "--out", "o.mcap"], "do not match the robot's"),
    (["replay", LOG, "rr", "--out", "/proc/o.mcap"], "--out: cannot write '/proc/o.mcap'"),
    (["replay", LOG, "rr", "--out", "adir"], "--out: 'adir' is a directory"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--fmi", "4"], "argument --fmi: invalid choice"),
    (["replay", LOG, "rr"], "required: --out"),
    # batch: specs, workers
    (["batch", "nope.toml", "--out", "b"], "nope.toml: no such file"),
    (["batch", "notoml.toml", "--out", "b"], "Expected '=' after a key"),
    (["batch", "adir", "--out", "b"], "adir: is a directory, not a batch spec"),
    (["batch", LOG, "--out", "b"], "not a text file"),
    (["batch", "unknown.toml", "--out", "b"], "unknown keys ['shell']"),
    (["batch", "spec.toml", "--out", "b", "--workers", "-3"], "--workers: -3 must be >= 0"),
    (["batch", "spec.toml", "--out", "b", "--workers", "x"], "argument --workers: invalid int value"),
    (["batch", "spec.toml", "--out", "b", "--scheduler", "bogus"], "'bogus' is not a Dask scheduler address"),
    (["batch", "spec.toml", "--out", "b", "--scheduler", "tcp://host"], "is not a Dask scheduler address"),
    (["batch", "spec.toml", "--out", "text.mcap"], "--out: 'text.mcap' is not a directory"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--inverse", "--window", "5"], "--window 5 s is longer than the motion"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--inverse", "--window", "0"], "--window: 0 must be"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--inverse", "--polyorder", "9"], "--polyorder must be 2 to 6"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--inverse", "--topic", "/nope"], "no JointState topic '/nope'"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--stamp", "gps"], "argument --stamp: invalid choice"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--plot", "/proc/x.png"], "--plot: cannot write '/proc/x.png'"),
    (["replay", LOG, "rr", "--out", "o.mcap", "--params", "nope.toml"], "--params: nope.toml: no such file"),
    # identify
    (["identify", LOG, "rr", "--out", "p.txt"], "--out: 'p.txt' must end in .toml"),
    (["identify", LOG, "rr", "--out", "p.toml"], "joint 2 (theta2) slides faster than --min-speed 0.05 in 0 samples"),
    (["identify", LOG, "rr", "--out", "p.toml", "--min-speed", "0"], "--min-speed: 0 must be"),
    (["identify", LOG, "rr", "--out", "p.toml", "--params", "mass"], "argument --params: invalid choice"),
    (["identify", LOG, "rr", "--out", "p.toml", "--params", "inertia"], "the motion excites 3 of the robot's 6 base"),
    (["identify", LOG, "panda", "--out", "p.toml"], "are not the robot's"),
    (["identify", "text.mcap", "rr", "--out", "p.toml"], "not an MCAP file"),
    (["identify", LOG, "rr"], "required: --out"),
    (["simulate", "rr", "--params", "notoml.toml"], "--params: notoml.toml: not a TOML file"),
    (["simulate", "rr", "--params", "listparam.toml"], "a parameter is a number"),
    (["build", "rr", "-o", "x.fmu", "--params", "adir"], "--params: adir is a directory"),
    # info and dynamics
    (["info", "text.mcap"], "not an MCAP file"),
    (["info", "empty.mcap"], "an empty file"),
    (["info", "adir"], "is a directory"),
    (["info", "nope.mcap"], "no such file"),
    (["info"], "required: log"),
    (["dynamics", "rr", "--q", "nan 0"], "--q: nan must be a finite number"),
    (["dynamics", "rr", "--q", "a b"], "--q: 'a' is not a number"),
    (["dynamics", "rr", "--q", "1e400 0"], "--q: 1e400 must be a finite number"),
    (["dynamics", "rr", "--qd", "1"], "--qd needs 2 values, got 1"),
    (["dynamics", "bad.urdf"], "no moving joint"),
    (["dynamics", "huge.yaml"], "larger than 1 MB is refused"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
]

TWO_JOINTS = """<robot name="two"><link name="l0"/>
<link name="l1"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>
<link name="l2"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>
<joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/><axis xyz="0 0 1"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/></joint>
</robot>"""


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("corpus")
    (d / "adir").mkdir()
    (d / "adir.fmu").mkdir()
    (d / "text.mcap").write_text("hello")
    (d / "empty.mcap").write_bytes(b"")
    (d / "notzip.fmu").write_text("not a zip")
    (d / "bad.urdf").write_text("<robot><link name='a'/></robot>")
    (d / "two.urdf").write_text(TWO_JOINTS)
    (d / "bomb.urdf").write_text('<!DOCTYPE r [<!ENTITY a "aaaa">]><robot name="&a;"/>')
    (d / "nan.toml").write_text('[[joint]]\ntype = "revolute"\nmass = nan\n')
    (d / "bad.csv").write_text("t,tau1\n0,1\n")
    (d / "notoml.toml").write_text("this is = not toml [")
    (d / "unknown.toml").write_text('robot = "rr"\nshell = "rm -rf /"\n')
    (d / "spec.toml").write_text('robot = "rr"\nstop_time = 0.01\n')
    (d / "listparam.toml").write_text('"link[1].mass" = [1, 2]\n')
    with (d / "huge.yaml").open("wb") as f:
        f.truncate(2 << 20)
    data = Path(LOG).read_bytes()
    (d / "cut.mcap").write_bytes(data[: len(data) // 2])
    return d


@pytest.mark.parametrize(("args", "message"), CORPUS, ids=[" ".join(a)[:60] for a, _ in CORPUS])
def test_a_bad_invocation_is_one_line_naming_the_problem_and_exit_status_2(workdir, capsys, monkeypatch, args, message):
    from harness.log import background

    monkeypatch.setattr(background, "SERVER", background.SERVER)  # `simulate` sets it for its process
    before = sorted(p.name for p in workdir.iterdir())
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        try:
            rc = main(args)
        except SystemExit as e:  # argparse's own refusals
            rc = e.code
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert rc == 2, (rc, err)
    assert len(lines) == 1 and lines[0].startswith("manip: error: "), err
    assert message in lines[0], lines[0]
    assert sorted(p.name for p in workdir.iterdir()) == before, "nothing is written"


def test_the_corpus_covers_every_subcommand():
    from harness.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert {a[0] for a, _ in CORPUS} >= set(sub.choices)  # type: ignore[union-attr]
    assert len(CORPUS) >= 80
