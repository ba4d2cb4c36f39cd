"""`manip batch SPEC.toml --out DIR [--workers N] [--scheduler ADDRESS]`: many forward
simulations on Dask.

The spec:

    robot = "panda"                # a preset, URDF, DH table, or fmu = "path.fmu"
    fmi = 2
    stop_time = 0.5
    step = 0.001
    input = "sine:1:0.5"           # the base input profile
    log = true                     # write DIR/runs/<id>.mcap for every run
    [set]                          # base parameters
    friction_model = "smooth"
    [grid]                         # every combination
    "payload_mass" = [0.0, 1.0, 2.0]
    [monte_carlo]                  # seeded samples, crossed with the grid
    runs = 20
    seed = 7
    [monte_carlo.params]
    "link[2].mass" = { dist = "uniform", low = 3.0, high = 4.0 }
    "joint[1].coulomb" = { dist = "normal", mean = 0.5, std = 0.05 }
    inputs = ["zero", "sine:1:0.5"]              # crossed with everything (replaces `input`)
    initial_states = [{ "q0[1]" = 0.0 }, { "q0[1]" = 0.5 }]

Runs are named by a hash of their settings, so re-running the same command skips the
finished ones. Each worker receives the FMU archive once, extracts it once and keeps one
instance, reset between runs. Results reach DIR/results/<id>.json as they come;
DIR/summary.parquet (one row per run) is written at the end, and also on Ctrl-C. A row holds the
run's settings, q_final[i], qd_final[i], max_abs_qdd, friction_energy_loss and input_work (integrals
of tau_f . qd and tau . qd, trapezoid rule), energy_initial and energy_final (kinetic + potential:
their change is input_work - friction_energy_loss), friction_events, limit_events, the times (fmu_wall_s: the FMU run;
wall_s: the whole run on the worker; worker_setup_s: the worker's one-time setup, on its first run), the
worker's pid and resident memory after the run (worker_rss_mb) and the status.

A spec is data: it names robots, numbers and input files, never code. An fmu = path is read for its robot
description; the workers run an FMU built from this installation's binaries. Results are written inside
DIR only, under the run hashes of the spec: a result under any other id is refused.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import os
import re
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

SPEC_KEYS = {
    "robot",
    "fmu",
    "fmi",
    "stop_time",
    "step",
    "input",
    "inputs",
    "log",
    "set",
    "grid",
    "monte_carlo",
    "initial_states",
    "tolerance",
}


class SpecError(ValueError):
    pass


class BatchError(RuntimeError):
    pass


MAX_SPEC_BYTES = 1 << 20
SCHEDULER_TIMEOUT = "20s"


@dataclass(frozen=True)
class RunSpec:
    id: str
    params: dict[str, Any]
    input: str
    stop_time: float
    step: float
    tolerance: float | None
    log: bool
    index: int = 0


@dataclass
class Batch:
    robot: str
    fmi: int
    runs: list[RunSpec] = field(default_factory=list)


def _sample(rng: np.random.Generator, name: str, d: dict[str, Any]) -> float:
    kind = d.get("dist", "uniform")
    try:
        if kind == "uniform":
            return float(rng.uniform(d["low"], d["high"]))
        if kind == "normal":
            return float(rng.normal(d["mean"], d["std"]))
        if kind == "lognormal":
            return float(rng.lognormal(d["mean"], d["sigma"]))
        if kind == "choice":
            return float(rng.choice(d["values"]))
    except KeyError as e:
        raise SpecError(f"monte_carlo.params.{name}: {kind} needs {e}") from None
    raise SpecError(f"monte_carlo.params.{name}: unknown distribution {kind!r} (uniform, normal, lognormal, choice)")


def load_spec(path: str | Path) -> Batch:
    path = Path(path)
    try:
        if path.is_dir():
            raise SpecError(f"{path}: is a directory, not a batch spec")
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise SpecError(f"{path}: larger than {MAX_SPEC_BYTES >> 20} MB: not a batch spec")
        spec = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SpecError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not a text file (a batch spec is TOML)") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: {e}") from None
    unknown = set(spec) - SPEC_KEYS
    if unknown:
        raise SpecError(f"{path}: unknown keys {sorted(unknown)}")
    robot = spec.get("fmu") or spec.get("robot")
    if not robot:
        raise SpecError(f"{path}: needs robot = ... or fmu = ...")
    base = dict(spec.get("set", {}))
    grid = spec.get("grid", {})
    names = list(grid)
    for k in names:
        if not isinstance(grid[k], list) or not grid[k]:
            raise SpecError(f"{path}: grid.{k} must be a non-empty list")
    points = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in names))]
    mc = spec.get("monte_carlo")
    if mc:
        rng = np.random.default_rng(int(mc.get("seed", 0)))
        samples = [{k: _sample(rng, k, d) for k, d in mc.get("params", {}).items()} for _ in range(int(mc["runs"]))]
        points = [{**p, **s} for p in points for s in samples]
    inputs = spec.get("inputs") or [spec.get("input", "zero")]
    states = spec.get("initial_states") or [{}]
    runs = []
    for k, (p, inp, st) in enumerate(itertools.product(points, inputs, states)):
        params = {**base, **p, **st}
        settings = {
            "robot": robot,
            "fmi": spec.get("fmi", 2),
            "params": params,
            "input": inp,
            "stop_time": spec.get("stop_time", 1.0),
            "step": spec.get("step", 1e-3),
            "tolerance": spec.get("tolerance"),
        }
        rid = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]
        runs.append(
            RunSpec(
                rid,
                params,
                inp,
                float(settings["stop_time"]),
                float(settings["step"]),
                settings["tolerance"],
                bool(spec.get("log", True)),
                k,
            )
        )
    return Batch(str(robot), int(spec.get("fmi", 2)), runs)


# ---- on the workers ------------------------------------------------------------

_WORKER_SESSIONS: dict[str, Any] = {}  # per worker process: FMU sha -> (Session, robot)


def _session(fmu_bytes: bytes, sha: str):  # type: ignore[no-untyped-def]
    """The worker's Session for this FMU: written and extracted once, one instance reused."""
    from .fmu.build import robot_of_fmu
    from .simulate import Session

    if sha not in _WORKER_SESSIONS:
        path = Path(tempfile.gettempdir()) / f"manip-batch-{os.getpid()}-{sha[:16]}.fmu"
        path.write_bytes(fmu_bytes)
        robot = robot_of_fmu(path)
        _WORKER_SESSIONS[sha] = (Session(path, robot), robot)
    return _WORKER_SESSIONS[sha]


def run_one(fmu_bytes: bytes, sha: str, run: RunSpec) -> dict[str, Any]:
    """One run on a worker; returns its summary row (and the MCAP bytes under '_mcap')."""
    from .core import Dynamics
    from .profiles import parse as parse_profile
    from .simulate import apply_sets, open_log, run_metadata

    row: dict[str, Any] = {
        "run": run.id,
        "index": run.index,
        "input": run.input,
        **{f"param:{k}": v for k, v in run.params.items()},
    }
    t0 = time.perf_counter()
    tmp, setup = None, 0.0
    try:
        fresh = sha not in _WORKER_SESSIONS
        session, robot = _session(fmu_bytes, sha)
        if fresh:  # the worker's one-time setup (FMU written, extracted, instantiated): not this run's time
            setup = time.perf_counter() - t0
        numeric = {k: float(v) for k, v in run.params.items() if k not in ("friction_model", "integrator")}
        model = apply_sets(robot, numeric)
        dyn = functools.cache(lambda: Dynamics(model))  # the core model, built only when needed (logs, controllers)
        q0 = np.array([float(run.params.get(f"q0[{i + 1}]", model.start_q[i])) for i in range(robot.n)])
        tau_of = parse_profile(run.input, dyn, q0, run.stop_time)
        writer = None
        if run.log:
            tmp = Path(tempfile.gettempdir()) / f"manip-run-{os.getpid()}-{run.id}.mcap"
            meta = run_metadata(
                robot, session, run.params, run.step, run.stop_time, run.input, run.tolerance, ["manip", "batch"]
            )
            writer = open_log(tmp, robot, meta, dyn(), run.step)
        try:
            res = session.run(
                lambda k, t, q, qd: tau_of(t, q, qd),
                round(run.stop_time / run.step),
                run.step,
                dict(run.params),
                writer,
                run.tolerance,
                summary=True,
            )
        finally:
            if writer:
                writer.close()
        row.update({f"q_final[{i + 1}]": float(v) for i, v in enumerate(res.q)})
        row.update({f"qd_final[{i + 1}]": float(v) for i, v in enumerate(res.qd)})
        row.update(
            {
                "max_abs_qdd": res.max_abs_qdd,
                "friction_energy_loss": res.friction_loss,
                "input_work": res.input_work,
                "energy_initial": res.energy[0],
                "energy_final": res.energy[1],
                "friction_events": res.events,
                "limit_events": res.limit_events,
                "fmu_wall_s": res.wall,
                "status": "ok",
                "error": "",
            }
        )
        if tmp is not None:
            row["_mcap"] = tmp.read_bytes()
    except Exception as e:  # a failing run is recorded, the batch goes on
        msg = str(e).strip().splitlines()
        row.update({"status": "error", "error": msg[-1] if msg else type(e).__name__})
        # the next run resets the instance (fmi2Reset / fmi3Reset work from any state)
    finally:
        if tmp is not None and tmp.exists():
            tmp.unlink()
    row["wall_s"] = time.perf_counter() - t0 - setup
    row["worker_setup_s"] = setup
    row["worker_pid"] = os.getpid()
    row["worker_rss_mb"] = resident_mb()
    return row


def resident_mb() -> float:
    """This process's resident memory now, in MiB (Linux; NaN elsewhere): flat over a worker's runs."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return float("nan")
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_chunk(fmu_bytes: bytes, sha: str, runs: list[RunSpec]) -> list[dict[str, Any]]:
    """Several runs in one Dask task: the scheduler's per-task cost (about a millisecond) is paid
    once per chunk instead of once per run."""
    return [run_one(fmu_bytes, sha, r) for r in runs]


def chunks(runs: list[RunSpec], workers: int) -> list[list[RunSpec]]:
    """Runs grouped for the workers: at least 8 chunks per worker (load balance, and little work
    lost on Ctrl-C), at most 8 runs per chunk."""
    size = max(1, min(8, len(runs) // (8 * max(workers, 1))))
    return [runs[i : i + size] for i in range(0, len(runs), size)]


# ---- on the client ---------------------------------------------------------------


def _write_summary(out: Path) -> Path:
    rows = [json.loads(p.read_text()) for p in sorted((out / "results").glob("*.json"))]
    df = pd.DataFrame(rows)
    if not df.empty:
        df = df.sort_values("index").reset_index(drop=True)
    path = out / "summary.parquet"
    tmp = path.with_suffix(".parquet.part")
    df.to_parquet(tmp, index=False)
    tmp.replace(path)
    return path


RUN_ID = re.compile(r"[0-9a-f]{12}")


def _save(out: Path, row: dict[str, Any], ids: set[str]) -> None:
    """A run's result and log, inside DIR only: its id must be one of this batch's run hashes (a worker,
    or a scheduler shared with others, could send anything)."""
    rid = row.get("run")
    if not isinstance(rid, str) or not RUN_ID.fullmatch(rid) or rid not in ids:
        raise BatchError(f"a worker returned a result for run {str(rid)[:40]!r}, which is not a run of this batch: "
                         "refused (nothing was written for it)")
    data = row.pop("_mcap", None)
    if data is not None:
        (out / "runs" / f"{row['run']}.mcap").write_bytes(data)
    part = out / "results" / f"{row['run']}.json.part"
    part.write_text(json.dumps(row))
    part.replace(out / "results" / f"{row['run']}.json")


CONNECT_ATTEMPTS = 3  # a stream closed during the handshake (a loaded scheduler) is tried again


def _connect(client_type: Any, scheduler: str) -> Any:
    """A client of the scheduler at ``scheduler``; a one-line BatchError where it cannot connect."""
    for attempt in range(CONNECT_ATTEMPTS):
        try:
            return client_type(scheduler, timeout=SCHEDULER_TIMEOUT)
        except Exception as e:  # OSError, TimeoutError, and Dask's TypeError for TLS without certificates
            if type(e).__name__ in ("StreamClosedError", "CommClosedError") and attempt + 1 < CONNECT_ATTEMPTS:
                time.sleep(0.5 * (attempt + 1))
                continue
            raise BatchError(f"--scheduler {scheduler}: cannot connect: {str(e).splitlines()[0]}") from None
    raise AssertionError("unreachable")


def run_batch(
    spec_path: str | Path,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
) -> pd.DataFrame:
    """Run every run of the spec not finished yet; returns the summary (also DIR/summary.parquet).
    workers = 0 runs serially in this process (no Dask)."""
    from .fmu.build import robot_of_fmu
    from .simulate import fmu_for, fmu_for_robot

    batch = load_spec(spec_path)
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    (out / "results").mkdir(parents=True, exist_ok=True)
    done = {p.stem.removesuffix(".json") for p in (out / "results").glob("*.json")}
    todo = [r for r in batch.runs if r.id not in done]
    ids = {r.id for r in batch.runs}
    # A spec is data: an fmu = path is read for its robot, and the workers run an FMU built from this
    # installation's own binaries, never binaries that came with the spec.
    if batch.robot.endswith(".fmu"):
        if not Path(batch.robot).is_file():
            raise SpecError(f"{spec_path}: fmu = {batch.robot!r} does not exist")
        fmu, _ = fmu_for_robot(robot_of_fmu(Path(batch.robot)), batch.fmi)
    else:
        fmu, _ = fmu_for(batch.robot, batch.fmi)
    fmu_bytes = fmu.read_bytes()
    sha = hashlib.sha256(fmu_bytes).hexdigest()
    bar = tqdm(total=len(batch.runs), initial=len(batch.runs) - len(todo), unit="run", disable=quiet, desc="batch")
    try:
        run_wall = 0.0
        if workers == 0:
            t_runs = time.perf_counter()
            for r in todo:
                _save(out, run_one(fmu_bytes, sha, r), ids)
                bar.update()
            run_wall = time.perf_counter() - t_runs
        else:
            from dask.distributed import Client, LocalCluster, as_completed

            cluster = None
            if scheduler:  # tls:// takes its certificates from Dask's configuration (docs/batch.md)
                client = _connect(Client, scheduler)
            else:
                cluster = LocalCluster(
                    n_workers=workers or os.cpu_count() or 1,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
                client = Client(cluster)
            futures = []
            try:
                client.wait_for_workers(1)
                data = client.scatter(fmu_bytes, broadcast=True)
                t_runs = time.perf_counter()
                n_workers = len(client.scheduler_info().get("workers", {})) or 1
                futures = [
                    client.submit(run_chunk, data, sha, c, key=f"manip-runs-{c[0].id}", pure=False)
                    for c in chunks(todo, n_workers)
                ]
                for fut in as_completed(futures):
                    for row in fut.result():
                        _save(out, row, ids)
                        bar.update()
                    fut.release()  # saved: the worker need not hold the rows (and logs) for us any longer
                run_wall = time.perf_counter() - t_runs
            finally:
                for f in futures:
                    f.cancel()
                client.close()
                if cluster is not None:
                    cluster.close()
    except (KeyboardInterrupt, BatchError):
        bar.close()
        _write_summary(out)  # what has finished is kept
        raise
    bar.close()
    _write_summary(out)
    df = pd.read_parquet(out / "summary.parquet")
    df.attrs["run_wall_s"] = run_wall  # from the first submitted run to the last result, cluster start excluded
    return df
