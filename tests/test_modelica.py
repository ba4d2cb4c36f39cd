"""The Modelica library (modelica/ManipulatorDynamics) compiled and simulated with rumoca, against
the FMU of the same robot: q to 1e-5 over 2 s, with and without friction; energy conservation."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

rm = pytest.importorskip("rumoca")

from harness.fmu.runner import Runner  # noqa: E402
from harness.robots.presets import rp, rr  # noqa: E402
from harness.robots.robot import Friction  # noqa: E402

LIB = Path(__file__).resolve().parent.parent / "modelica"
PKG = LIB / "ManipulatorDynamics"


def simulate_mo(
    model: str, stop: float, params: dict[str, float] | None = None, root: Path = LIB, tmp: Path | None = None
):
    """Compile and simulate ``model`` with ``params`` as modifiers (a small model extending it, since
    rumoca compiles structural parameters such as frictionModel in); results sampled at t = k ms."""
    roots = [str(root)]
    if params:
        assert tmp is not None
        mods = ", ".join(f"{k} = {v!r}" for k, v in params.items())
        (tmp / "Variant.mo").write_text(f"model Variant\n  extends {model}({mods});\nend Variant;\n")
        roots.append(str(tmp))
        path, name = tmp / "Variant.mo", "Variant"
    else:
        path, name = root / (model.replace(".", "/") + ".mo"), model
    m = rm.Session(roots=roots).load(str(path), model=name)
    r = m.simulate(t=(0, stop), dt=1e-3, config=rm.SimConfig(rtol=1e-10, atol=1e-12))
    data, names, t = r.to_numpy(), r.names, np.asarray(r.time)
    grid = np.arange(round(stop / 1e-3) + 1) * 1e-3
    # event instants appear twice in the output: sample the grid points (left limits at events)
    keep = np.searchsorted(t, grid, side="left")
    return grid, {nm: data[k][np.minimum(keep, len(t) - 1)] for k, nm in enumerate(names)}


def test_every_file_parses_and_the_package_orders_match():
    files = sorted(PKG.rglob("*.mo"))
    assert len(files) >= 25
    for f in files:
        assert rm.validate(str(f)) == [], f
    for order in PKG.rglob("package.order"):
        listed = order.read_text().split()
        here = {p.stem for p in order.parent.glob("*.mo") if p.name != "package.mo"}
        here |= {p.name for p in order.parent.iterdir() if p.is_dir()}
        assert set(listed) == here, order


def test_a_broken_copy_is_rejected(tmp_path):
    copy = tmp_path / "ManipulatorDynamics"
    shutil.copytree(PKG, copy)
    f = copy / "Functions" / "rnea.mo"
    f.write_text(f.read_text().replace("end rnea;", "end rnea"))  # a missing semicolon
    assert rm.validate(str(f)) != []
    with pytest.raises(rm.RumocaError):
        simulate_mo("ManipulatorDynamics.Examples.RR", 0.1, root=tmp_path)


@pytest.mark.parametrize("model", ["RR", "RP", "PUMA560"])
def test_examples_are_balanced_and_simulate(model):
    t, out = simulate_mo(f"ManipulatorDynamics.Examples.{model}", 0.5)
    assert t[-1] == pytest.approx(0.5) and np.all(np.isfinite(out["chain.q[1]"]))


def fmu_q(fmus, robot, tau, stop: float, friction: str, params: dict[str, float]) -> np.ndarray:
    with Runner(fmus.get(robot, 2)) as r:
        r.initialize(tolerance=1e-10, friction_model=friction, **params)
        rows = [r.vector("q")]
        for _ in range(round(stop / 1e-3)):
            r.set_tau(tau)
            r.step(1e-3)
            rows.append(r.vector("q"))
    return np.array(rows)


FR = Friction(viscous=0.3, coulomb=0.4, static=0.4, smooth_velocity=0.05)


def friction_sets(n: int) -> dict[str, float]:
    out = {}
    for i in range(1, n + 1):
        out |= {
            f"joint[{i}].viscous": FR.viscous,
            f"joint[{i}].coulomb": FR.coulomb,
            f"joint[{i}].static": FR.static,
            f"joint[{i}].smooth_velocity": FR.smooth_velocity,
        }
    return out


MO_FRICTION = {
    "frictionModel": 1,
    "viscous": FR.viscous,
    "coulomb": FR.coulomb,
    "static": FR.static,
    "smoothVelocity": FR.smooth_velocity,
}


@pytest.mark.parametrize("friction", [False, True])
def test_rr_matches_the_fmu(fmus, friction, tmp_path):
    _, out = simulate_mo("ManipulatorDynamics.Examples.RR", 2.0, MO_FRICTION if friction else {}, tmp=tmp_path)
    q_mo = np.stack([out["chain.q[1]"], out["chain.q[2]"]], axis=1)
    q_fmu = fmu_q(fmus, rr(), [3.0, -1.0], 2.0, "smooth" if friction else "none", friction_sets(2) if friction else {})
    assert q_mo.shape == q_fmu.shape
    assert np.abs(q_mo - q_fmu).max() < 1e-5


@pytest.mark.parametrize("friction", [False, True])
def test_rp_matches_the_fmu(fmus, friction, tmp_path):
    _, out = simulate_mo("ManipulatorDynamics.Examples.RP", 2.0, MO_FRICTION if friction else {}, tmp=tmp_path)
    q_mo = np.stack([out["chain.q[1]"], out["chain.q[2]"]], axis=1)
    q_fmu = fmu_q(fmus, rp(), [6.0, 9.0], 2.0, "smooth" if friction else "none", friction_sets(2) if friction else {})
    assert np.abs(q_mo - q_fmu).max() < 1e-5


def test_frictionless_rr_conserves_energy(tmp_path):
    _, out = simulate_mo("ManipulatorDynamics.Examples.RR", 2.0, {"tau1": 0.0, "tau2": 0.0}, tmp=tmp_path)
    E = out["chain.kinetic"] + out["chain.potential"]
    assert np.abs(E - E[0]).max() < 1e-6 * np.abs(out["chain.potential"]).max()
    assert out["chain.kinetic"].max() > 1.0  # it did move


RAMP = """model Ramp "one revolute joint in a horizontal plane, a torque ramp against static friction"
  ManipulatorDynamics.SerialChain chain(n = 1, dh = [0, 0, 0, 0], mass = {2.0}, com = [0.5, 0, 0],
    gravity = {0, 0, -9.81}, frictionModel = 2, friction(each coulomb = 1.0, each static = 1.5));
  ManipulatorDynamics.Examples.RampTorque source(rate = 2.0);
equation
  connect(source.flange, chain.flange[1]);
end Ramp;
"""


def test_stick_slip_component_breaks_away_at_the_static_coefficient(tmp_path):
    """tau = 2 t against static 1.5 and dynamic 1.0 on I = m c^2 = 0.5: stuck until t* = 0.75, then
    qdd = (2 t - 1) / 0.5, so q(2) = [2 s^3/3 - s^2 + 0.375 s] from 0.75 to 2 = 25/12."""
    (tmp_path / "Ramp.mo").write_text(RAMP)
    m = rm.Session(roots=[str(LIB), str(tmp_path)]).load(str(tmp_path / "Ramp.mo"), model="Ramp")
    r = m.simulate(t=(0, 2), dt=1e-3, config=rm.SimConfig(rtol=1e-10, atol=1e-12))
    data, names, t = r.to_numpy(), r.names, np.asarray(r.time)
    mode, q = data[names.index("chain.jointFriction[1].mode")], data[names.index("chain.q[1]")]
    assert np.all(q[t < 0.75 - 1e-9] == 0.0)  # exactly at rest while stuck
    assert t[np.argmax(mode != 0)] == pytest.approx(0.75, abs=1e-9)
    assert q[-1] == pytest.approx(25 / 12, rel=1e-8)
