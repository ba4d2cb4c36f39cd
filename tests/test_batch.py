"""Batch simulation on Dask: a LocalCluster and real scheduler/worker processes give the same
final states as serial runs, bitwise; failures stay in their run; resume skips finished runs."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.batch import load_spec, run_batch

SPEC = """
robot = "rr"
stop_time = 0.2
step = 0.001
log = {log}
inputs = ["sine:2:1", "constant:1,-0.5"]
[set]
friction_model = "stick_slip"
"joint[1].static" = 3.0
"joint[2].static" = 3.0
[grid]
"joint[1].coulomb" = [0.0, 1.0, 2.0, 2.5, 3.0]
[monte_carlo]
runs = 5
seed = 11
[monte_carlo.params]
"link[2].mass" = {{ dist = "uniform", low = 0.5, high = 2.0 }}
"joint[2].viscous" = {{ dist = "normal", mean = 0.2, std = 0.05 }}
"""


def write_spec(tmp_path: Path, log: bool = False, extra: str = "") -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(SPEC.format(log=str(log).lower()) + extra)
    return p


def final_states(df: pd.DataFrame) -> np.ndarray:
    cols = [c for c in df.columns if c.startswith(("q_final", "qd_final"))]
    return df.sort_values("run")[cols].to_numpy()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    spec = write_spec(d)
    return spec, run_batch(spec, d / "out", workers=0, quiet=True)


def test_spec_expands_grid_monte_carlo_and_inputs(serial):
    spec, df = serial
    runs = load_spec(spec).runs
    assert len(runs) == 5 * 5 * 2 == len(df) and len({r.id for r in runs}) == 50
    assert (df["status"] == "ok").all()
    masses = df["param:link[2].mass"].to_numpy()
    assert masses.min() >= 0.5 and masses.max() <= 2.0 and len(set(masses)) == 5  # seeded: 5 distinct samples


def test_every_summary_row_balances_energy(serial):
    """Conservation of energy, dE/dt = tau . qd - tau_f . qd: for every run of the spec (stick-slip,
    Monte Carlo masses, sines and constants), the change of kinetic + potential energy between the
    FMU's first and last outputs equals the input work less the friction loss that the harness
    integrated from the FMU's qd and tau_f (trapezoid rule, tau held). Measured: within 5.9e-6 J,
    4.8e-5 of the run's largest term (the rule's O(h^2) error at h = 1 ms, with CVODE at 1e-6)."""
    _, df = serial
    ok = df[df.status == "ok"]
    assert len(ok) == 50 and (ok.friction_energy_loss > 0.01).sum() > 20 and ok.input_work.abs().max() > 0.1
    residual = (ok.energy_final - ok.energy_initial) - (ok.input_work - ok.friction_energy_loss)
    scale = ok[["energy_initial", "input_work", "friction_energy_loss"]].abs().max(axis=1)
    assert residual.abs().max() < 2e-5 and (residual.abs() / scale).max() < 2e-4
    assert (ok.friction_energy_loss >= 0).all() and (ok.max_abs_qdd > 0).all()


def test_local_cluster_of_two_workers_equals_serial_bitwise(serial, tmp_path):
    spec, df = serial
    dist = run_batch(spec, tmp_path / "out", workers=2, quiet=True)
    np.testing.assert_array_equal(final_states(dist), final_states(df))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_real_scheduler_and_worker_processes_give_the_same_results(serial, tmp_path):
    spec, df = serial
    port = _free_port()
    dask = str(Path(sys.executable).parent / "dask")
    sched = subprocess.Popen(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        from dask.distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(f"tcp://127.0.0.1:{port}", timeout=5) as c:
                    if len(c.scheduler_info()["workers"]) >= 2:
                        break
            except OSError:
                pass
            assert time.time() < deadline, "the Dask worker processes did not come up"
            time.sleep(0.5)
        dist = run_batch(spec, tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}", quiet=True)
        np.testing.assert_array_equal(final_states(dist), final_states(df))
    finally:
        for p in (worker, sched):
            p.terminate()
            p.wait(timeout=30)


def test_a_bad_value_fails_only_its_run(tmp_path):
    spec = write_spec(tmp_path)
    text = spec.read_text().replace(
        '"joint[1].coulomb" = [0.0, 1.0, 2.0, 2.5, 3.0]',
        '"joint[1].coulomb" = [0.0, 1.0]\n"payload_mass" = [0.5, -2.0]',
    )
    spec.write_text(text)
    df = run_batch(spec, tmp_path / "out", workers=0, quiet=True)
    bad = df[df["param:payload_mass"] < 0]
    assert len(bad) == 20 and (bad["status"] == "error").all()
    assert bad["error"].str.contains(r"payload_mass = -2: must be finite and >= 0").all()
    assert (df[df["param:payload_mass"] > 0]["status"] == "ok").all()


def test_resume_skips_finished_runs_and_logs_are_written(tmp_path):
    spec = write_spec(tmp_path, log=True)
    text = spec.read_text().replace("runs = 5", "runs = 1")
    spec.write_text(text)
    out = tmp_path / "out"
    first = run_batch(spec, out, workers=0, quiet=True)
    assert len(list((out / "runs").glob("*.mcap"))) == len(first) == 10
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "results").glob("*.json")}
    victims = sorted(stamps)[:3]
    for v in victims:
        (out / "results" / v).unlink()
    again = run_batch(spec, out, workers=0, quiet=True)
    assert len(again) == 10
    after = {p.name: p.stat().st_mtime_ns for p in (out / "results").glob("*.json")}
    assert sorted(k for k in after if after[k] != stamps.get(k)) == victims  # only the missing runs ran again
    np.testing.assert_array_equal(final_states(again), final_states(first))


def test_ctrl_c_leaves_a_consistent_summary(tmp_path):
    spec = write_spec(tmp_path)
    # runs long enough (about 0.1 s each) that the interrupt lands while the batch is running
    spec.write_text(spec.read_text().replace("stop_time = 0.2", "stop_time = 20.0"))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "harness.cli", "batch", str(spec), "--out", str(out), "--workers", "0", "--quiet"],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list((out / "results").glob("*.json"))) < 3:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    df = pd.read_parquet(out / "summary.parquet")
    assert 3 <= len(df) < 50 and len(df) == len(list((out / "results").glob("*.json")))
    assert (df["status"] == "ok").all()


@pytest.mark.parametrize("robot_name", ["panda", "puma560", "rr"])
def test_parameter_sets_applied_in_place_equal_a_rebuilt_robot(robot_name):
    """apply_sets changes single link/joint fields in place (the batch's per-run path); the result
    equals the robot rebuilt from the FMU's whole parameter table with the same values."""
    from dataclasses import replace

    from harness.fmu.build import robot_from_values
    from harness.simulate import _parameters, apply_sets, fmu_for

    _, robot = fmu_for(robot_name, 2)
    sets = {
        "link[2].mass": 1.5, "link[2].com[2]": 0.1, "link[1].inertia[5]": 0.01, "joint[2].static": 0.7,
        "joint[1].viscous": 0.2, "joint[2].armature": 0.2, "q0[2]": 0.4, "gravity[3]": -9.7,
        "payload_mass": 2.0, "payload_com[1]": 0.05, "qd0[1]": 0.3,
    }  # fmt: skip
    kinds, values = _parameters(robot)
    rebuilt = robot_from_values(list(kinds), {**values, **sets})
    got = apply_sets(robot, sets)
    unnamed = lambda r: (tuple(replace(x, name="") for x in r.links), r.q0, r.gravity, r.payload_mass, r.payload_com)  # noqa: E731
    assert unnamed(got) == unnamed(rebuilt)
    assert [(j.friction, j.armature) for j in got.joints] == [(j.friction, j.armature) for j in rebuilt.joints]
    assert got.links[1].mass == 1.5 and got.joints[1].friction.static == 0.7


def test_a_result_under_an_id_that_is_not_a_run_hash_is_refused(tmp_path):
    """Workers (or a shared scheduler) could send any row: only this batch's run hashes are written."""
    from harness.batch import BatchError, _save

    (tmp_path / "runs").mkdir()
    (tmp_path / "results").mkdir()
    ids = {"0123456789ab"}
    for bad in ("../../escape", "0123456789ac", "/etc/passwd", "0123456789AB", None, 7):
        with pytest.raises(BatchError, match="not a run of this batch"):
            _save(tmp_path, {"run": bad, "_mcap": b"x"}, ids)
    _save(tmp_path, {"run": "0123456789ab", "_mcap": b"log"}, ids)
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert written == ["results/0123456789ab.json", "runs/0123456789ab.mcap"]


def test_an_fmu_named_by_a_spec_runs_with_this_installations_binaries(tmp_path):
    """A spec is data: fmu = PATH is read for its robot. Its binaries, here replaced by junk, never run."""
    import zipfile

    from harness.fmu.build import build_fmu
    from harness.robots.presets import rr

    good = build_fmu(rr(), tmp_path / "rr.fmu", 2)
    trojan = tmp_path / "trojan.fmu"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(trojan, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            dst.writestr(item, b"\x7fELF junk" if item.filename.startswith("binaries/") else data)
    body = 'stop_time = 0.05\ninputs = ["sine:2:1"]\n'
    (tmp_path / "a.toml").write_text(f'fmu = "{trojan}"\n' + body)
    (tmp_path / "b.toml").write_text('robot = "rr"\n' + body)
    a = run_batch(tmp_path / "a.toml", tmp_path / "a", workers=0, quiet=True)
    b = run_batch(tmp_path / "b.toml", tmp_path / "b", workers=0, quiet=True)
    assert (a["status"] == "ok").all()
    np.testing.assert_array_equal(final_states(a), final_states(b))


def _self_signed(tmp_path: Path) -> tuple[str, str]:
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(cert),
                    "-days", "1", "-subj", "/CN=manip-test"], check=True, capture_output=True)  # fmt: skip
    return str(cert), str(key)


def test_a_tls_scheduler_with_dasks_own_security_configuration(serial, tmp_path):
    """A shared cluster over TLS: scheduler and workers started with certificates, the client's taken
    from Dask's configuration (distributed.comm.tls.*), as docs/batch.md shows. Without it: one line."""
    import dask

    from harness.batch import BatchError

    spec, df = serial
    cert, key = _self_signed(tmp_path)
    tls = ["--tls-ca-file", cert, "--tls-cert", cert, "--tls-key", key]
    port = _free_port()
    dask_cli = str(Path(sys.executable).parent / "dask")
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("scheduler", "worker")}
    sched = subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                              "--protocol", "tls", *tls],
                             stdout=subprocess.DEVNULL, stderr=logs["scheduler"])  # fmt: skip
    address = f"tls://127.0.0.1:{port}"
    worker = subprocess.Popen([dask_cli, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
                               *tls], stdout=subprocess.DEVNULL, stderr=logs["worker"])  # fmt: skip

    def tails() -> str:  # what the scheduler and the workers said, for a failure's message
        return " | ".join(f"{k}: " + " / ".join((tmp_path / f"{k}.log").read_text().splitlines()[-4:]) for k in logs)

    config = {
        "distributed.comm.tls.ca-file": cert,
        "distributed.comm.tls.client.cert": cert,
        "distributed.comm.tls.client.key": key,
        "distributed.comm.require-encryption": True,
    }
    try:
        from dask.distributed import Client

        with dask.config.set(config):
            deadline = time.time() + 120  # the workers start slowly under ASan on a loaded machine
            while True:
                try:
                    with Client(address, timeout=5) as c:
                        if len(c.scheduler_info()["workers"]) >= 2:
                            break
                except OSError:
                    pass
                assert sched.poll() is None and worker.poll() is None, f"a Dask process ended: {tails()}"
                assert time.time() < deadline, f"the TLS scheduler and workers did not come up: {tails()}"
                time.sleep(0.5)
            dist = run_batch(spec, tmp_path / "out", scheduler=address, quiet=True)
        np.testing.assert_array_equal(final_states(dist), final_states(df))
        with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
            with pytest.raises(BatchError, match=rf"--scheduler {address}: cannot connect"):
                run_batch(spec, tmp_path / "refused", scheduler=address, quiet=True)
    finally:
        for p in (worker, sched):
            p.terminate()
            p.wait(timeout=30)
        for f in logs.values():
            f.close()


def test_a_batch_of_400_runs_on_two_workers_loses_none(tmp_path):
    """The short version of `make soak`'s 5,000 runs: every run is in the summary once, from two workers,
    each row with its worker's resident memory (the soak checks that it stays flat)."""
    spec = tmp_path / "many.toml"
    spec.write_text(
        'robot = "rr"\nstop_time = 0.02\nlog = false\ninputs = ["sine:2:1"]\n[monte_carlo]\nruns = 400\nseed = 3\n'
        '[monte_carlo.params]\n"link[2].mass" = { dist = "uniform", low = 0.5, high = 2.0 }\n'
    )
    df = run_batch(spec, tmp_path / "out", workers=2, quiet=True)
    assert len(df) == 400 and df["run"].is_unique and (df["status"] == "ok").all()
    assert sorted(df["index"]) == list(range(400))
    assert df["worker_pid"].nunique() == 2 and (df["worker_rss_mb"] > 0).all()
    assert len(list((tmp_path / "out" / "results").glob("*.json"))) == 400
