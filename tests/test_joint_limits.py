"""Hard joint stops and actuator effort limits in the FMU, against closed forms and an independent
impulse-momentum computation with the lecture's M(q) of the RR arm."""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk, ellipkinc

from harness.fmu.build import build_fmu, describe
from harness.fmu.runner import FMUError, Runner
from harness.robots.presets import rr
from harness.robots.robot import Friction, Joint, Link, Robot
from tests.fmu_fixtures import simulate
from tests.lecture import rr_mvg

G, L = 9.81, 1.0
QS = -1.2  # the pendulum's lower stop (rad): it falls onto it from the horizontal
EVENT = r"t = (\S+): joint (\d+) hits its (\w+) stop at qd = (\S+): (?:rebounds at|rests on it, e =) (\S+)"


def pendulum(lower: float = QS, upper: float = math.pi) -> Robot:
    """A point mass m = 1 at l = 1 on a revolute joint, gravity -g Y0: m l^2 qdd = -m g l cos q."""
    return Robot(
        name="pendulum",
        joints=(Joint(name="theta", lower=lower, upper=upper),),
        links=(Link(mass=1.0, com=(L, 0.0, 0.0)),),
        gravity=(0.0, -G, 0.0),
    )


def falling_time(q: float) -> float:
    """Time for the pendulum released at rest from q = 0 to fall to q: with theta = q + pi/2 from the bottom,
    sin(theta/2) = k sin(phi), k = sin(theta0/2), t = sqrt(l/g) (K(k) - F(phi, k))."""
    k = math.sin(math.pi / 4)
    phi = math.asin(math.sin((q + math.pi / 2) / 2) / k)
    return math.sqrt(L / G) * (ellipk(k * k) - ellipkinc(phi, k * k))


def energy_trace(path, stop: float, h: float, tolerance: float, **params):  # type: ignore[no-untyped-def]
    """t, q (steps+1, n) and the total energy K + U at every communication point (torque-free)."""
    r = Runner(path)
    r.initialize(tolerance=tolerance, **params)
    q, energy = [r.vector("q")], [r.get("kinetic_energy") + r.get("potential_energy")]
    for _ in range(round(stop / h)):
        r.step(h)
        q.append(r.vector("q"))
        energy.append(r.get("kinetic_energy") + r.get("potential_energy"))
    return np.arange(len(q)) * h, np.array(q), np.array(energy), r


def impacts(runner: Runner) -> list[tuple[float, int, str, float, float]]:
    out = []
    for rec in runner.log:
        if m := re.match(EVENT, rec.message):
            out.append((float(m[1]), int(m[2]), m[3], float(m[4]), float(m[5])))
    return out


def leave_times(runner: Runner) -> list[float]:
    return [float(m[1]) for r in runner.log if (m := re.match(r"t = (\S+): joint \d+ leaves its", r.message))]


@pytest.fixture(scope="module")
def pendulum_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], object]:
    root = tmp_path_factory.mktemp("limits")
    return {
        (fm, v): build_fmu(pendulum(), root / f"pendulum-{fm}-{v}.fmu", v, friction_model=fm)
        for fm in ("none", "stick_slip")
        for v in (2, 3)
    }


# ---- a 1-DoF pendulum falling onto its stop -------------------------------------------------------


@pytest.mark.parametrize("version", [2, 3])
def test_impact_time_and_velocity_against_the_closed_form(pendulum_fmus, version):
    _, _, r = simulate(pendulum_fmus["none", version], 1.0, 1e-3, tolerance=1e-12, **{"joint[1].restitution": 1.0})
    (t, joint, side, qd_minus, qd_plus), *rest = impacts(r)
    v = -math.sqrt(2 * G * -math.sin(QS) / L)  # energy: 1/2 m l^2 qd^2 = m g l (sin 0 - sin qs)
    assert (joint, side) == (1, "lower")
    assert abs(t - falling_time(QS)) < 1e-8
    assert abs(qd_minus - v) < 1e-8 * abs(v)
    assert qd_plus == pytest.approx(-qd_minus, rel=1e-11)  # e = 1 (the log prints 12 digits)
    assert not rest  # it rises back to q = 0 at 2 t_impact: the next impact is at 3 t_impact
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_elastic_rebound_returns_to_the_release_height(pendulum_fmus, version):
    _, out, r = simulate(pendulum_fmus["none", version], 1.6, 1e-3, tolerance=1e-12, outputs=("q",),
                         **{"joint[1].restitution": 1.0})  # fmt: skip
    second = impacts(r)[1]
    assert abs(second[0] - 3 * falling_time(QS)) < 1e-8
    assert out["q"].max() <= 1e-9  # q = 0 is the apex
    assert out["q"].min() >= QS
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_rebound_with_e_half_rises_to_e_squared_of_the_drop(pendulum_fmus, version):
    e, h = 0.5, 1e-4
    t, q, energy, r = energy_trace(pendulum_fmus["none", version], 1.4, h, 1e-12, **{"joint[1].restitution": e})
    hits = impacts(r)
    assert hits[0][4] == pytest.approx(-e * hits[0][3], rel=1e-11)  # qd+ = -e qd-
    t1, t2 = hits[0][0], hits[1][0]
    # the apex between the first two impacts, by a parabola through the three highest samples
    k = np.flatnonzero((t > t1) & (t < t2))
    top = k[np.argmax(q[k, 0])]
    y0, y1, y2 = q[top - 1 : top + 2, 0]
    apex = y1 + (y0 - y2) ** 2 / (8 * (2 * y1 - y0 - y2))
    rise, drop = math.sin(apex) - math.sin(QS), math.sin(0.0) - math.sin(QS)  # m g l sin q is the height energy
    assert abs(rise / drop - e**2) < 1e-6
    # and the energy after the impact, exactly: E+ - V(qs) = e^2 (E- - V(qs))
    v_stop = -G * L * math.sin(QS)  # the potential output is -m g^T p = m g l sin q
    assert energy[0] == pytest.approx(0.0, abs=1e-12)
    after = energy[k]
    np.testing.assert_allclose((after + v_stop) / (energy[0] + v_stop), e**2, rtol=1e-8)
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_bounces_that_converge_come_to_rest_exactly_on_the_stop(pendulum_fmus, version):
    e = 0.5
    t, out, r = simulate(pendulum_fmus["none", version], 4.0, 1e-3, tolerance=1e-10, outputs=("q", "qd"),
                         **{"joint[1].restitution": e})  # fmt: skip
    hits = impacts(r)
    speeds = np.array([-h[3] for h in hits])
    # qd- of bounce k+1 = e qd- of bounce k, where the bounce rises far above what the tolerance resolves
    # (rtol |q| ~ 1e-10: a bounce at 0.1 rad/s rises 1.4e-3 rad)
    resolved = speeds[:-1] > 0.1
    assert resolved.sum() >= 5
    np.testing.assert_allclose((speeds[1:] / speeds[:-1])[resolved], e, rtol=1e-6)
    assert np.all(np.diff(speeds) < 0)
    assert 5 < len(hits) < 40  # a finite sequence (Zeno's ends where the rebound is not resolved)
    last = np.searchsorted(t, hits[-1][0]) + 1
    assert np.all(out["q"][last:] == QS) and np.all(out["qd"][last:] == 0.0)
    assert r.at_limit()[0] == -1 and r.get("limit_events") == len(hits)
    assert out["q"].min() >= QS
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_plastic_stop_rests_exactly_and_holds_the_gravity_torque(pendulum_fmus, version):
    t, out, r = simulate(pendulum_fmus["none", version], 2.0, 1e-3, tolerance=1e-10, outputs=("q", "qd", "tau_limit"))
    (t_hit, *_), = impacts(r)
    after = t > t_hit
    assert np.all(out["q"][after] == QS) and np.all(out["qd"][after] == 0.0)
    # resting: qdd = 0 and the stop's reaction is the gravity torque m g l cos qs
    np.testing.assert_allclose(out["tau_limit"][after], G * L * math.cos(QS), rtol=1e-12)
    assert r.at_limit()[0] == -1 and r.get("limit_events") == 1 and r.get("qdd[1]") == 0.0
    r.close()


def test_a_resting_joint_leaves_where_a_torque_ramp_reverses_the_reaction(pendulum_fmus):
    """FMI 2 input derivatives: tau = k (t - 1) from t = 1; the reaction m g l cos qs - tau crosses 0 at
    t* = 1 + m g l cos(qs) / k, an event located inside a step."""
    k, h = 2.0, 1e-3
    r = Runner(pendulum_fmus["none", 2])
    r.initialize(tolerance=1e-10)
    t_star = 1.0 + G * L * math.cos(QS) / k
    q = []
    for step in range(3000):
        t = step * h
        if t >= 1.0 - 1e-12:
            r.set_tau([k * (t - 1.0)])
            r.set_tau_derivatives([k])
        r.step(h)
        q.append(r.vector("q")[0])
    q = np.array(q)
    times = np.arange(1, 3001) * h
    (t_leave,) = leave_times(r)
    assert abs(t_leave - t_star) < 1e-8
    on_stop = (times > falling_time(QS) + h) & (times <= t_star - h)
    assert np.all(q[on_stop] == QS)  # on the stop, exactly, until the reaction reverses
    assert np.all(q >= QS) and q[-1] > QS + 1e-3  # then it rises off the stop
    assert r.at_limit()[0] == 0 and r.get("limit_events") == 2
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_held_torque_that_pulls_off_the_stop_releases_at_that_communication_point(pendulum_fmus, version):
    tau = 1.1 * G * L * math.cos(QS)
    t, out, r = simulate(pendulum_fmus["none", version], 2.0, 1e-3, tau=lambda t, r: [tau if t >= 1.0 - 1e-9 else 0.0],
                         tolerance=1e-10, outputs=("q",))  # fmt: skip
    assert leave_times(r) == [pytest.approx(1.0, abs=1e-12)]
    assert np.all(out["q"][t <= 1.0 + 1e-9][-400:] == QS) and np.all(out["q"][t > 1.0] > QS)
    r.close()


# ---- limits together with stick-slip friction -----------------------------------------------------


@pytest.mark.parametrize("version", [2, 3])
def test_stops_and_stick_slip_share_the_load_by_their_modes(pendulum_fmus, version):
    """On the stop the stop takes the load (no friction); pulled off below break-away, friction holds the joint
    at the bound; pushed back into the stop beyond break-away, it rests on the stop again."""
    g_stop = G * L * math.cos(QS)
    phases = [(0.0, 0.0), (1.0, g_stop + 1.0), (2.0, g_stop - 1.0), (3.0, g_stop - 3.0)]

    def tau(t: float, r: Runner) -> list[float]:
        return [next(v for t0, v in reversed(phases) if t >= t0 - 1e-9)]

    r = Runner(pendulum_fmus["stick_slip", version])
    r.initialize(tolerance=1e-10, **{"joint[1].coulomb": 1.5, "joint[1].static": 2.0})
    seen = {}
    for step in range(4000):
        t = step * 1e-3
        r.set_tau(tau(t, r))
        r.step(1e-3)
        if step in (999, 1999, 2999, 3999):
            seen[round(t + 1e-3)] = (r.vector("q")[0], r.at_limit()[0], bool(r.stuck()[0]), r.get("tau_friction[1]"),
                                     r.get("tau_limit[1]"))  # fmt: skip
    assert seen[1] == (QS, -1, False, 0.0, pytest.approx(g_stop, rel=1e-12))  # fell, sliding, onto the stop
    assert seen[2] == (QS, 0, True, pytest.approx(1.0, rel=1e-9), 0.0)  # pulled off: friction holds it there
    assert seen[3] == (QS, 0, True, pytest.approx(-1.0, rel=1e-9), 0.0)  # pushed in, below break-away: held
    assert seen[4] == (QS, -1, False, 0.0, pytest.approx(3.0, rel=1e-9))  # beyond break-away: onto the stop
    r.close()


# ---- the RR arm: impulses through M, energy -------------------------------------------------------

RR = {"l1": 1.0, "l2": 1.0, "m1": 1.0, "m2": 1.0, "g": 9.81}


def rr_with_elbow_stop(lower: float, upper: float, e: float) -> Robot:
    base = rr()
    j2 = replace(base.joints[1], lower=lower, upper=upper, restitution=e)
    return replace(base, name=f"rr_elbow_{e}", joints=(base.joints[0], j2))


def reference_with_impacts(q0, qd0, upper: float, e: float, t_end: float):
    """The RR arm's motion with its elbow stop, independently: the lecture's M, V, G integrated by scipy, and
    at each impact qd+ = qd- + M^-1 e2 p with p from qd+_2 = -e qd-_2 (impulse-momentum, M dqd = e2 p).
    Returns the state at t_end and the impacts (t, qd-, qd+, the effective kinetic energy qd-_2^2 / 2 (M^-1)_22)."""

    def f(t, x):
        M, V, Gv = rr_mvg(x[:2], x[2:], **RR)
        return [*x[2:], *np.linalg.solve(M, -V - Gv)]

    def hit(t, x):
        return x[1] - upper

    hit.terminal, hit.direction = True, 1.0
    t, x, events = 0.0, np.array([*q0, *qd0], dtype=float), []
    while True:
        sol = solve_ivp(f, (t, t_end), x, method="DOP853", rtol=1e-13, atol=1e-13, events=hit)
        if sol.status != 1:
            return sol.y[:, -1], events
        t, x = float(sol.t_events[0][0]), sol.y_events[0][0].copy()
        M, _, _ = rr_mvg(x[:2], x[2:], **RR)
        Minv = np.linalg.inv(M)
        p = -(1 + e) * x[3] / Minv[1, 1]
        events.append((t, x[2:].copy(), x[2:] + Minv[:, 1] * p, 0.5 * x[3] ** 2 / Minv[1, 1]))
        x[2:] = x[2:] + Minv[:, 1] * p
        x[1] = upper


@pytest.mark.parametrize("e", [0.5, 1.0])
def test_elbow_impact_matches_the_impulse_momentum_equations(tmp_path, e):
    upper, q0, qd0 = 0.6, (0.0, 0.0), (0.5, 3.0)
    robot = rr_with_elbow_stop(-math.pi, upper, e)
    path = build_fmu(robot, tmp_path / "rr.fmu", 2, friction_model="none")
    t, out, r = simulate(path, 0.3, 1e-3, tolerance=1e-12, outputs=("q", "qd"),
                         **{"qd0[1]": qd0[0], "qd0[2]": qd0[1]})  # fmt: skip
    hits = impacts(r)
    t_ref, qd_minus, qd_plus, _ = reference_with_impacts(q0, qd0, upper, e, 0.3)[1][0]
    assert len(hits) >= 1 and abs(hits[0][0] - t_ref) < 1e-8
    assert abs(hits[0][3] - qd_minus[1]) < 1e-8 and abs(hits[0][4] - qd_plus[1]) < 1e-12 + 1e-9 * abs(qd_plus[1])
    # the shoulder's velocity jumped through M: compare the whole state after the impact
    k = np.searchsorted(t, t_ref) + 20  # 20 steps after it
    ref, _ = reference_with_impacts(q0, qd0, upper, e, t[k])
    np.testing.assert_allclose(out["q"][k], ref[:2], atol=1e-8)
    np.testing.assert_allclose(out["qd"][k], ref[2:], atol=1e-7)
    assert out["q"][:, 1].max() <= upper
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_elastic_stops_conserve_energy_and_q_stays_in_range(tmp_path, version):
    robot = rr_with_elbow_stop(-0.8, 0.8, 1.0)
    path = build_fmu(robot, tmp_path / "rr.fmu", version, friction_model="none")
    _, q, energy, r = energy_trace(path, 2.0, 1e-3, 1e-10, **{"qd0[2]": 4.0})
    scale = max(abs(energy[0]), 0.5 * 4.0**2)  # the initial kinetic energy's order
    assert r.get("limit_events") >= 2
    assert np.abs(energy - energy[0]).max() < 1e-6 * scale
    assert np.all(np.abs(q[:, 1]) <= 0.8)
    r.close()


def test_an_impact_loses_one_minus_e_squared_of_the_effective_kinetic_energy(tmp_path):
    e, upper, q0, qd0 = 0.3, 0.6, (0.0, 0.0), (0.5, 3.0)
    path = build_fmu(rr_with_elbow_stop(-math.pi, upper, e), tmp_path / "rr.fmu", 2, friction_model="none")
    t, _, energy, r = energy_trace(path, 0.3, 1e-3, 1e-12, **{"qd0[1]": qd0[0], "qd0[2]": qd0[1]})
    t_hit, _, _, effective = reference_with_impacts(q0, qd0, upper, e, 0.3)[1][0]
    before, after = energy[t < t_hit], energy[t > t_hit]
    np.testing.assert_allclose(before, before[0], rtol=1e-8)
    np.testing.assert_allclose(after[0] - before[0], -(1 - e**2) * effective, rtol=1e-6)
    assert np.all(np.diff(energy) <= 1e-9)  # never rises
    r.close()


def lcp_reference(q, qd, e: float):
    """Both joints at their upper stops moving at qd: the impulses of the impact, by enumerating the active
    sets (the one whose impulses all push off, p <= 0, and which leaves no joint moving into its stop)."""
    M, _, _ = rr_mvg(np.array(q), np.array(qd), **RR)
    Minv = np.linalg.inv(M)
    v = np.array(qd, dtype=float)
    for k in (2, 1):
        for A in itertools.combinations(range(2), k):
            idx = list(A)
            # qd+ = -e qd- for a joint that hits, 0 for one in contact that moved off but is pushed back on
            change = np.where(v[idx] > 0, -(1 + e) * v[idx], -v[idx])
            p = np.linalg.solve(Minv[np.ix_(idx, idx)], change)
            plus = v + Minv[:, idx] @ p
            others = [i for i in range(2) if i not in A]
            if np.all(p <= 1e-12) and all(plus[i] <= 1e-12 for i in others):
                return plus, set(A)
    raise AssertionError("no consistent active set")


@pytest.mark.parametrize("qd0, active", [((1.0, 2.0), {0, 1}), ((2.0, -3.0), {0, 1}), ((1.0, -5.0), {0})])
@pytest.mark.parametrize("e", [0.0, 0.5])
def test_a_simultaneous_impact_of_two_joints(tmp_path, qd0, active, e):
    """Both joints start on their upper stops (q0 = upper): the impact is at t = 0. With qd0 = (1, 2) both
    hit and both impulses act. With (2, -3) joint 2 moves off its stop, but joint 1's impulse alone would
    turn it back into it: its stop acts too and holds it (qd+_2 = 0). With (1, -5) it moves off fast enough
    and only joint 1's impulse acts."""
    q0 = (0.5, 0.8)
    base = replace(rr(), gravity=(0.0, 0.0, -9.81))
    joints = tuple(replace(j, lower=-math.pi, upper=u, restitution=e) for j, u in zip(base.joints, q0, strict=True))
    robot = replace(base, name="rr_two_stops", joints=joints, q0=q0)
    path = build_fmu(robot, tmp_path / "rr.fmu", 2, friction_model="none")
    r = Runner(path)
    r.initialize(tolerance=1e-10, **{"qd0[1]": qd0[0], "qd0[2]": qd0[1]})
    plus, A = lcp_reference(q0, qd0, e)
    assert A == active
    np.testing.assert_allclose(r.vector("qd"), plus, rtol=1e-12, atol=1e-12)
    assert np.all(r.vector("qd") <= 0.0)  # no joint moves into its stop
    # a joint left at rest on its stop stays there while its reaction pushes it off the stop (the dynamics decide)
    at = r.at_limit()
    assert all(i in A and abs(plus[i]) < 1e-12 for i in range(2) if at[i])
    if e == 0.0:
        assert list(at) == [int(i in A) for i in range(2)]
    r.step(1e-3)
    assert np.all(r.vector("q") <= q0)
    r.close()


# ---- effort limits --------------------------------------------------------------------------------


@pytest.mark.parametrize("version", [2, 3])
def test_effort_limit_equals_inputs_clipped_by_hand(tmp_path, version):
    robot = replace(rr(), gravity=(0.0, 0.0, -9.81))
    path = build_fmu(robot, tmp_path / "rr.fmu", version, friction_model="smooth")

    def tau(t, r):
        return [3.0 * math.sin(5 * t), -2.5 * math.cos(3 * t)]

    def clipped(t, r):
        return list(np.clip(tau(t, r), [-2.0, -1.0], [2.0, 1.0]))

    _, a, ra = simulate(path, 2.0, 1e-3, tau=tau, tolerance=1e-8, outputs=("q", "qd"),
                        **{"joint[1].effort_limit": 2.0, "joint[2].effort_limit": 1.0})  # fmt: skip
    _, b, rb = simulate(path, 2.0, 1e-3, tau=clipped, tolerance=1e-8, outputs=("q", "qd"))
    assert np.array_equal(a["q"], b["q"]) and np.array_equal(a["qd"], b["qd"])
    _, c, rc = simulate(path, 2.0, 1e-3, tau=tau, tolerance=1e-8, outputs=("q",))
    assert np.abs(c["q"] - a["q"]).max() > 1e-2  # the clipping did something
    for r in (ra, rb, rc):
        r.close()


# ---- bad input ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "values, message",
    [
        ({"joint[1].lower": 1.0, "joint[1].upper": 0.5}, r"joint\[1\]\.lower = 1 > joint\[1\]\.upper = 0\.5"),
        ({"joint[1].lower": math.nan}, r"joint\[1\]\.lower = nan refused"),
        ({"joint[1].upper": math.nan}, r"joint\[1\]\.upper = nan refused"),
        ({"joint[1].restitution": 1.5}, r"joint\[1\]\.restitution = 1\.5 is outside \[0, 1\]"),
        ({"joint[1].restitution": -0.1}, r"joint\[1\]\.restitution = -0\.1 is outside \[0, 1\]"),
        ({"joint[1].effort_limit": -1.0}, r"joint\[1\]\.effort_limit = -1 is outside"),
        ({"q0[1]": -1.5}, r"q0\[1\] = -1\.5 is outside \[joint\[1\]\.lower, joint\[1\]\.upper\] = \[-1\.2, 3\.14"),
        ({"joint[1].lower": math.inf}, r"joint\[1\]\.lower = \+inf: no position is allowed"),
    ],
)
@pytest.mark.parametrize("version", [2, 3])
def test_bad_limits_are_refused_naming_the_variable(pendulum_fmus, values, message, version):
    r = Runner(pendulum_fmus["none", version])
    with pytest.raises(FMUError, match=message):
        r.initialize(**values)
    r.close()


@pytest.mark.parametrize(
    "joint, message",
    [
        ({"lower": 1.0, "upper": 0.0}, r"joint\[1\]\.lower = 1\.0 > joint\[1\]\.upper = 0\.0"),
        ({"lower": math.nan}, r"joint\[1\]\.lower = nan"),
        ({"restitution": 2.0}, r"joint\[1\]\.restitution = 2\.0: must be in \[0, 1\]"),
        ({"lower": 0.5}, r"q0\[1\] = 0\.0 is outside"),
    ],
)
def test_bad_limits_in_a_robot_description(joint, message):
    base = pendulum(lower=-math.inf)
    with pytest.raises(ValueError, match=message):
        replace(base, joints=(replace(base.joints[0], **joint),), q0=(0.0,))


def test_no_q0_starts_inside_the_range():
    assert pendulum(lower=0.3, upper=1.0).start_q == (0.3,)
    assert pendulum(lower=-2.0, upper=-0.5).start_q == (-0.5,)


# ---- published ranges from the URDFs --------------------------------------------------------------

PANDA = {  # Franka Emika's datasheet (and example-robot-data's panda.urdf): rad, N m
    "lower": [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    "upper": [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    "effort_limit": [87, 87, 87, 87, 12, 12, 12],
}
UR5 = {  # example-robot-data's ur5_robot.urdf (ROS-Industrial ur_description): the elbow at +-pi
    "lower": [-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi],
    "upper": [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi],
    "effort_limit": [150, 150, 150, 28, 28, 28],
}


@pytest.mark.parametrize("name, published", [("panda", PANDA), ("ur5", UR5)])
def test_urdf_robots_get_their_published_ranges(tmp_path, name, published):
    from harness.robots.resolve import resolve
    from tests.conftest import ur5_urdf

    robot = resolve("panda" if name == "panda" else str(ur5_urdf()))
    path = build_fmu(robot, tmp_path / f"{name}.fmu", 3)
    import zipfile

    res = tmp_path / "res"
    with zipfile.ZipFile(path) as z:
        z.extract("resources/robot.txt", res)
    start = {v.name: v.start for v in describe(res / "resources", 3)}
    for key, values in published.items():
        got = [start[f"joint[{i + 1}].{key}"] for i in range(robot.n)]
        np.testing.assert_allclose(got, values, rtol=1e-4 if name == "ur5" else 0, atol=1e-12)


def test_a_robot_without_limits_has_none():
    from harness.robots.resolve import resolve

    free = resolve("panda").without_limits()
    assert not free.has_limits and resolve("panda").has_limits


def test_friction_model_is_kept_apart(pendulum_fmus):
    """A joint on its stop carries no friction: the stop takes the load (smooth friction, viscous too)."""
    path = pendulum_fmus["stick_slip", 2]
    friction = {"joint[1].viscous": 0.2, "joint[1].coulomb": 0.5, "joint[1].static": 0.5}
    _, out, r = simulate(path, 1.5, 1e-3, tolerance=1e-10, outputs=("tau_friction", "tau_limit"),
                         friction_model="smooth", **friction)  # fmt: skip
    assert r.at_limit()[0] == -1
    assert out["tau_friction"][-1, 0] == 0.0
    np.testing.assert_allclose(out["tau_limit"][-1, 0], G * L * math.cos(QS), rtol=1e-12)
    r.close()



def test_a_dh_table_gives_limits_and_refuses_unknown_ones(tmp_path):
    from harness.robots.dh_table import DHTableError, load_dh_table

    row = 'type = "revolute"\na = 0.5\nmass = 1.0\ncom = [0.25, 0, 0]\n'
    path = tmp_path / "arm.toml"
    path.write_text(f"[[joint]]\n{row}limit = {{ lower = -1.0, upper = 2.0, restitution = 0.3, effort = 5.0 }}\n"
                    f"[[joint]]\n{row}")  # fmt: skip
    robot = load_dh_table(path)
    j1, j2 = robot.joints
    assert (j1.lower, j1.upper, j1.restitution, j1.effort_limit) == (-1.0, 2.0, 0.3, 5.0)
    assert (j2.lower, j2.upper, j2.restitution, j2.effort_limit) == (-math.inf, math.inf, 0.0, math.inf)
    path.write_text(f"[[joint]]\n{row}limit = {{ lower = -1.0, hi = 2.0 }}\n")
    with pytest.raises(DHTableError, match=r"joint 1: limit: unknown keys \['hi'\]"):
        load_dh_table(path)
    path.write_text(f"[[joint]]\n{row}limit = {{ lower = 1.0, upper = -1.0 }}\n")
    with pytest.raises(DHTableError, match=r"joint\[1\]\.lower = 1\.0 > joint\[1\]\.upper = -1\.0"):
        load_dh_table(path)


URDF = """<robot name="one">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <joint name="j1" type="{kind}"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>{limit}</joint>
</robot>"""


@pytest.mark.parametrize(
    "kind, limit, expect",
    [
        ("revolute", '<limit lower="-0.5" upper="1.5" effort="20" velocity="1"/>', (-0.5, 1.5, 20.0)),
        ("revolute", '<limit lower="-0.5" upper="1.5" effort="0" velocity="1"/>', (-0.5, 1.5, math.inf)),
        ("continuous", '<limit effort="7" velocity="1"/>', (-math.inf, math.inf, 7.0)),
        ("continuous", "", (-math.inf, math.inf, math.inf)),
    ],
)
def test_urdf_limits(kind, limit, expect):
    from harness.robots.urdf import load_urdf

    j = load_urdf(URDF.format(kind=kind, limit=limit)).joints[0]
    assert (j.lower, j.upper, j.effort_limit) == expect


def test_a_urdf_with_lower_above_upper_is_refused():
    from harness.robots.urdf import URDFError, load_urdf

    with pytest.raises(URDFError, match=r"joint 'j1' <limit>: lower = 2\.0 > upper = 1\.0"):
        load_urdf(URDF.format(kind="revolute", limit='<limit lower="2" upper="1" effort="1" velocity="1"/>'))


@pytest.mark.parametrize("version", [2, 3])
def test_a_state_saved_on_a_stop_continues_bitwise(pendulum_fmus, version):
    """The stop's mode and the event count travel with a serialized state."""
    r = Runner(pendulum_fmus["none", version])
    r.initialize(tolerance=1e-10)
    for _ in range(700):  # onto the stop (t = 0.507)
        r.step(1e-3)
    assert r.at_limit()[0] == -1
    from tests.test_fmu_states import deserialize_and_set, serialize

    data, t0 = serialize(r), r.time
    tau = G * L * math.cos(QS) * 1.5  # pulls it off the stop
    first = []
    for _ in range(300):
        r.set_tau([tau])
        r.step(1e-3)
        first.append(r.vector("q")[0])
    events = r.get("limit_events")
    deserialize_and_set(r, data)
    r.time = t0
    assert r.at_limit()[0] == -1 and r.get("limit_events") == 1
    again = []
    for _ in range(300):
        r.set_tau([tau])
        r.step(1e-3)
        again.append(r.vector("q")[0])
    assert again == first and r.get("limit_events") == events == 2
    r.close()


def test_build_no_limits_drops_the_stops_and_the_effort_limits(tmp_path):
    """`manip build panda --no-limits`: every stop at +-inf and no effort limit, in the FMU's own table."""
    import subprocess
    import sys
    import zipfile

    out = tmp_path / "free.fmu"
    p = subprocess.run([sys.executable, "-m", "harness.cli", "build", "panda", "-o", str(out), "--no-limits",
                        "--platform", "x86_64-linux"], capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(out) as z:
        z.extract("resources/robot.txt", tmp_path)
    start = {v.name: v.start for v in describe(tmp_path / "resources", 2)}
    for i in range(1, 8):
        assert (start[f"joint[{i}].lower"], start[f"joint[{i}].upper"]) == (-math.inf, math.inf)
        assert start[f"joint[{i}].effort_limit"] == math.inf


def test_the_falling_panda_stays_in_its_ranges_without_spurious_events(tmp_path):
    """The open-loop Panda with stick-slip friction falls onto its stops under sine torques (the benchmark's
    motion, 3 s). Every CVODE restart has its event: before the stop indicators were offset by a hair and
    joints pushed back onto their stops came to rest, joints set moving off a bound fired a root at every
    step (8,265 restarts for 103 events). And q stays in the published ranges at every communication point,
    to the offset of a joint that left its stop from rest: until it is off by 10 absolute tolerances its
    indicator is offset by that much, so it may come back that far beyond the stop (8.0e-6 at tolerance 1e-6
    on joint 6, under Adams) before its impact sets it on the stop (docs/joint-limits.md)."""
    from harness.robots.presets import panda

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05, smooth_velocity=1e-3)
    robot = panda().with_friction(fr)
    path = build_fmu(robot, tmp_path / "panda.fmu", 2)
    _, out, r = simulate(path, 3.0, 1e-3, tau=lambda t, r: [3.0 * math.sin(2 * t + 0.7 * i) for i in range(7)],
                         tolerance=1e-6, outputs=("q",))  # fmt: skip
    s = r.statistics()
    assert s["limit_events"] > 20 and s["events"] > 20
    assert s["reinits"] <= 2 * (s["events"] + s["limit_events"]) + 20, s
    lower, upper = np.array([j.lower for j in robot.joints]), np.array([j.upper for j in robot.joints])
    q = out["q"]
    beyond = np.maximum(q - upper, lower - q)
    assert beyond.max() <= 10 * 1e-6  # start_distance: 10 absolute tolerances (FMU_ATOL_SCALE 1)
    for k, i in zip(*np.nonzero(beyond > 1e-9), strict=True):  # and the impact sets it on the stop at once
        assert k + 1 < len(q) and q[k + 1, i] in (lower[i], upper[i]), (k, i, beyond[k, i])
    r.close()
