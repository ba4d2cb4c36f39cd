"""Stick-slip friction in the FMU: holding, break-away timing, sliding with the dynamic
coefficient, joints sticking together, and dissipation."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness.robots.presets import rr
from harness.robots.robot import Friction
from tests.fmu_fixtures import simulate

H = 1e-3


def horizontal_rr():
    """The lecture's RR arm with gravity along -z, normal to its plane: G = 0."""
    from dataclasses import replace

    return replace(rr(), name="rr_horizontal", gravity=(0.0, 0.0, -9.81))


def friction_params(i: int, f: Friction) -> dict[str, float]:
    return {f"joint[{i}].coulomb": f.coulomb, f"joint[{i}].static": f.static, f"joint[{i}].viscous": f.viscous}


def event_times(runner, text: str) -> list[float]:
    return [float(m.group(1)) for r in runner.log if (m := re.match(r"t = (\S+): " + text, r.message))]


@pytest.mark.parametrize("version", [2, 3])
def test_a_joint_held_below_break_away_stays_exactly_at_rest(fmus, version):
    path = fmus.get(horizontal_rr(), version)
    params = {
        **friction_params(1, Friction(coulomb=1.5, static=2.0)),
        **friction_params(2, Friction(coulomb=1.5, static=2.0)),
        "q0[1]": 0.3,
        "q0[2]": -0.2,
    }
    t, out, r = simulate(
        path, 5.0, H, tau=lambda t, r: [1.9 * np.sin(t), -1.5], tolerance=1e-8, outputs=("q", "qd"), **params
    )
    assert np.abs(out["q"] - [0.3, -0.2]).max() < 1e-12
    assert np.all(out["qd"] == 0.0)
    assert r.stuck().all() and r.get("friction_events") == 0
    # the reaction is the applied torque (G = V = 0): within the static limit
    np.testing.assert_allclose(r.vector("tau_friction"), [1.9 * np.sin(t[-2]), -1.5], rtol=1e-12)
    r.close()


def test_a_torque_ramp_breaks_away_at_the_predicted_step(fmus):
    """Inputs are held over a step: joint 1 breaks away at the first communication point
    where the ramp k t exceeds its static limit; joint 2 (static 3) keeps holding."""
    path = fmus.get(horizontal_rr(), 2)
    k, static = 1.0, 2.0
    params = {
        **friction_params(1, Friction(coulomb=1.5, static=static)),
        **friction_params(2, Friction(coulomb=1.5, static=3.0)),
    }
    t, out, r = simulate(path, 3.0, H, tau=lambda t, r: [k * t, 0.0], tolerance=1e-8, outputs=("q", "qd"), **params)
    n_break = int(np.argmax(k * t > static))  # first point where tau exceeds the static limit
    assert np.all(out["qd"][: n_break + 1, 0] == 0.0)  # at rest up to that point
    assert out["qd"][n_break + 1, 0] > 0.0  # moving after the step that starts there
    assert np.all(out["qd"][:, 1] == 0.0)
    r.close()


def test_a_free_joints_torque_steps_break_the_stuck_one_away_at_the_predicted_step(fmus):
    """Joint 1 sticks while joint 2 slides under a staircase of held torques; joint 1's holding torque
    is the reaction -M12 qdd2 - V1 (the lecture's closed form, q1 fixed, G = 0), which jumps with every
    stair. It breaks away at the first communication point where that reaction, with the new torque,
    exceeds its static limit. Between the stairs the mode checks are decided from the last right-hand
    side (statistics: modes_kept) instead of a locked solve."""
    static1, fc2 = 2.0, 0.1
    path = fmus.get(horizontal_rr(), 2)
    params = {
        **friction_params(1, Friction(coulomb=1.5, static=static1)),
        **friction_params(2, Friction(coulomb=fc2, static=fc2)),
    }
    stairs = lambda t: 0.3 + 0.25 * np.floor(t / 0.05 + 1e-9)  # noqa: E731
    t, out, r = simulate(path, 0.3, H, tau=lambda t, r: [0.0, stairs(t)], tolerance=1e-8, outputs=("q", "qd"), **params)
    q2, qd1, qd2 = out["q"][:, 1], out["qd"][:, 0], out["qd"][:, 1]

    def reaction(k: int, tau2: float) -> float:  # l1 = l2 = m1 = m2 = 1, qd1 = 0
        M12, M22 = 1.0 + np.cos(q2[k]), 1.0
        qdd2 = (tau2 - fc2) / M22  # joint 2 slides forwards from t = 0: tau_f2 = +fc2
        return -M12 * qdd2 + np.sin(q2[k]) * qd2[k] ** 2

    new = np.array([abs(reaction(k, stairs(t[k]))) for k in range(len(t) - 1)])
    k_break = int(np.argmax(new > static1))
    assert 0 < k_break and abs(reaction(k_break, stairs(t[k_break - 1]))) < static1  # the stair crosses it
    assert np.all(qd1[: k_break + 1] == 0.0) and qd1[k_break + 1] != 0.0
    assert np.all(qd2[1:] > 0.0)
    slips = event_times(r, r"1 stuck joint\(s\) slip as the inputs change")  # joint 2 at 0, joint 1 at the stair
    assert slips == pytest.approx([0.0, t[k_break]], abs=1e-12)
    assert r.statistics()["modes_kept"] > 0.9 * k_break
    r.close()


def test_break_away_time_found_by_root_finding(fmus):
    """Joint 2 swings under gravity while joint 1 holds; the reaction on joint 1 grows until it
    reaches joint 1's static limit. The instant is predicted by integrating the 1-DOF pendulum of
    the lecture's equations (q1 fixed) with an event on |tau_f1| = static."""
    l1 = l2 = m1 = m2 = 1.0
    g = 9.81
    fc2, static1 = 0.2, 20.0
    tau1 = 0.0  # joint 1's reaction starts at |-G_1 - M12 qdd2| = 10.2 and grows as joint 2 falls

    def terms(q2, qd2):
        c2, s2 = np.cos(q2), np.sin(q2)
        M12, M22 = l2**2 * m2 + l1 * l2 * m2 * c2, l2**2 * m2
        G1, G2 = m2 * l2 * g * c2 + (m1 + m2) * l1 * g, m2 * l2 * g * c2
        V1 = -m2 * l1 * l2 * s2 * qd2**2
        return M12, M22, G1, G2, V1

    def f(_t, x):
        q2, qd2 = x
        _, M22, _, G2, _ = terms(q2, qd2)
        tf2 = fc2 * (np.sign(qd2) if qd2 != 0 else -1.0)  # released downwards at t = 0
        return [qd2, (0.0 - G2 - tf2) / M22]

    def reaction_hits_limit(_t, x):
        q2, qd2 = x
        M12, _, G1, _, V1 = terms(q2, qd2)
        return abs(tau1 - M12 * f(0, x)[1] - V1 - G1) - static1

    reaction_hits_limit.terminal = True
    ref = solve_ivp(f, (0, 2), [0.0, 0.0], events=reaction_hits_limit, rtol=1e-12, atol=1e-12, method="DOP853")
    t_star = ref.t_events[0][0]
    path = fmus.get(rr(), 2)
    params = {
        **friction_params(1, Friction(coulomb=5.0, static=static1)),
        **friction_params(2, Friction(coulomb=fc2, static=fc2)),
    }
    _, _, r = simulate(path, 1.5, H, tau=lambda t, r: [tau1, 0.0], tolerance=1e-10, **params)
    slips = event_times(r, "joint 1 slips")
    assert slips, r.log
    assert abs(slips[0] - t_star) < 1e-6, (slips[0], t_star)
    r.close()


def test_sliding_uses_the_dynamic_coefficient(fmus):
    """Joint 1 spins at qd0 = 2 with joint 2 stuck: it decelerates at coulomb/M11 = 1.5/5 and
    stops at t = 2 M11 / 1.5, having turned qd0^2 M11 / (2 * 1.5). The static coefficient (3)
    would give half of that. Then it sticks."""
    path = fmus.get(horizontal_rr(), 2)
    params = {
        **friction_params(1, Friction(coulomb=1.5, static=3.0)),
        **friction_params(2, Friction(coulomb=50.0, static=100.0)),
        "qd0[1]": 2.0,
    }
    _, out, r = simulate(path, 8.0, H, tolerance=1e-10, outputs=("q", "qd"), **params)
    M11 = 5.0
    t_stop, angle = 2.0 * M11 / 1.5, 4.0 * M11 / 3.0
    stops = event_times(r, "joint 1 stops")
    assert stops and abs(stops[0] - t_stop) < 1e-6
    assert abs(out["q"][-1, 0] - angle) < 1e-6
    assert r.stuck().all() and np.all(out["qd"][-1] == 0.0)
    r.close()


def test_coupled_joints_stick_together_and_stay(fmus):
    path = fmus.get(horizontal_rr(), 2)
    fr = Friction(coulomb=3.0, static=3.5)
    params = {**friction_params(1, fr), **friction_params(2, fr), "qd0[1]": 1.5, "qd0[2]": -2.0}
    t, out, r = simulate(path, 6.0, H, tolerance=1e-9, outputs=("q", "qd"), **params)
    assert r.stuck().all()
    last = t > 5.0
    assert np.all(out["qd"][last] == 0.0)
    assert np.all(out["q"][last] == out["q"][-1])  # no chattering: exactly constant
    assert r.get("friction_events") >= 2
    r.close()


@pytest.mark.parametrize("model", ["stick_slip", "smooth"])
def test_friction_never_raises_the_energy(fmus, model):
    path = fmus.get(rr(), 2)
    fr = Friction(viscous=0.05, coulomb=0.4, static=0.6, stribeck_velocity=0.1, smooth_velocity=1e-3)
    params = {
        **friction_params(1, fr),
        **friction_params(2, fr),
        "q0[1]": 0.5,
        "q0[2]": 0.3,
        "friction_model": model,
        **{f"joint[{i}].stribeck_velocity": 0.1 for i in (1, 2)},
    }
    r_out = simulate(path, 4.0, H, tolerance=1e-9, outputs=("q",), **params)
    _, _, r = r_out
    E = []
    r.reset()
    r.initialize(tolerance=1e-9, **params)
    for _ in range(4000):
        r.step(H)
        E.append(r.get("kinetic_energy") + r.get("potential_energy"))
    E = np.array(E)
    assert np.all(np.diff(E) <= 1e-7 * np.abs(E).max())
    assert E[0] - E[-1] > 0.1  # it did dissipate
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_a_joint_that_creeps_away_from_rest_does_not_chatter(fmus, version):
    """A ceiling-mounted Panda (gravity +z) hanging at q = 0, swung by sinusoids: joints that stop
    and cannot hold slide on from rest with an acceleration near zero. Before the start offset of
    the stop indicator, qd's sign was integration noise there and joint 6 stopped and slid on
    10000 times at t = 4.45015674 (the step was refused). Now: few events, none repeated at one
    instant."""
    from harness.robots.presets import panda

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05)
    path = fmus.get(panda().without_limits().with_friction(fr), version, key="panda_stick_slip_free")
    amp, phase = np.array([0.5, 6, 0.5, 4, 0.5, 1.5, 0.5]), 0.7 * np.arange(7)
    params = {"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}, "friction_model": "stick_slip"}
    _, out, r = simulate(path, 5.0, H, tau=lambda t, r: amp * np.sin(2 * t + phase), tolerance=1e-6, **params)
    stops = event_times(r, r"joint \d stops")
    assert 20 < r.get("friction_events") < 300
    assert len(stops) == len(set(stops))  # no joint stopped twice at one instant
    assert np.ptp(out["q"][:, 1]) > 0.05  # joint 2 swings
    r.close()


def test_stop_indicators_that_reuse_the_last_right_hand_side_keep_the_accuracy(fmus):
    """At a step's end the stuck joints' stop indicators take their friction torques from the last
    right-hand side (CVODE's final Newton iterate) where every stuck joint is farther than 1 % of
    its static limit from it. The hanging Panda, which holds joints stuck most of the time: nearly
    every indicator call is served so, and q over 3 s agrees with a run at tolerance 1e-10 as well
    as a tolerance of 1e-8 allows (4.2e-5 with every indicator computed exactly)."""
    from harness.robots.presets import panda

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05)
    path = fmus.get(panda().without_limits().with_friction(fr), 2, key="panda_stick_slip_free")
    amp, phase = np.array([0.5, 6, 0.5, 4, 0.5, 1.5, 0.5]), 0.7 * np.arange(7)
    params = {"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}, "friction_model": "stick_slip"}
    q, stats = {}, {}
    for tol in (1e-8, 1e-10):
        _, out, r = simulate(path, 3.0, H, tau=lambda t, r: amp * np.sin(2 * t + phase), tolerance=tol, **params)
        q[tol], stats[tol] = out["q"], r.statistics()
        r.close()
    roots, reused = stats[1e-8]["roots"], stats[1e-8]["roots_reused"]
    assert reused > 0.9 * roots > 1000
    assert np.abs(q[1e-8] - q[1e-10]).max() < 2e-4
