"""Co-simulation semantics of the FMU: validation, saved states, reset, threads, energy
conservation, and refusals of bad parameters, inputs and call orders."""

from __future__ import annotations

import ctypes as C
import re
import threading

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from harness.fmu.runner import FMUError, Runner
from harness.robots.presets import PRESETS, panda, preset, rr
from tests.fmu_fixtures import simulate

H = 1e-3


@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validate_every_preset(fmus, name, version):
    problems = validate_fmu(str(fmus.get(preset(name), version)))
    assert problems == []


def drive(r: Runner, steps: int, t0: float = 0.0) -> np.ndarray:
    out = []
    for k in range(steps):
        t = t0 + k * H
        r.set_tau([3.0 * np.sin(5 * t), -2.0 * np.cos(3 * t)])
        r.step(H)
        out.append(np.concatenate([r.vector("q"), r.vector("qd"), r.vector("tau_friction")]))
    return np.array(out)


STICKY = {"joint[1].coulomb": 1.0, "joint[1].static": 1.5, "joint[2].coulomb": 1.0, "joint[2].static": 1.5}


@pytest.mark.parametrize("version", [2, 3])
def test_restoring_a_saved_state_reproduces_the_run_bitwise(fmus, version):
    r = Runner(fmus.get(rr(), version))
    r.initialize(tolerance=1e-8, **STICKY)
    drive(r, 500)
    state = r.fmu.getFMUState() if version == 3 else r.fmu.getFMUstate()
    t_saved = r.time
    first = drive(r, 800, t_saved)
    # restore the saved state, and a serialized copy, and continue with the same inputs
    r.fmu.setFMUState(state) if version == 3 else r.fmu.setFMUstate(state)
    r.time = t_saved
    again = drive(r, 800, t_saved)
    np.testing.assert_array_equal(again, first)
    blob = r.fmu.serializeFMUState(state) if version == 3 else r.fmu.serializeFMUstate(state)
    copy = r.fmu.deserializeFMUState(blob) if version == 3 else r.fmu.deSerializeFMUstate(blob)
    r.fmu.setFMUState(copy) if version == 3 else r.fmu.setFMUstate(copy)
    r.time = t_saved
    np.testing.assert_array_equal(drive(r, 800, t_saved), first)
    assert r.get("friction_events") > 0  # the rollback crossed stick-slip events
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_reset_then_a_second_run_equals_the_first(fmus, version):
    r = Runner(fmus.get(rr(), version))
    r.initialize(tolerance=1e-8, **STICKY)
    first = drive(r, 1000)
    r.reset()
    r.initialize(tolerance=1e-8, **STICKY)
    np.testing.assert_array_equal(drive(r, 1000), first)
    r.close()


def test_two_instances_in_two_threads_equal_running_alone(fmus):
    path = fmus.get(panda(), 2)

    def run(out: list) -> None:
        with Runner(path) as r:
            r.initialize(tolerance=1e-8, friction_model="stick_slip")
            rows = []
            for k in range(1500):
                r.set_tau(2.0 * np.sin(np.arange(7) + 4.0 * k * H))
                r.step(H)
                rows.append(r.vector("q"))
            out.append(np.array(rows))

    alone: list = []
    run(alone)
    results: list[list] = [[], []]
    threads = [threading.Thread(target=run, args=(results[i],)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for res in results:
        np.testing.assert_array_equal(res[0], alone[0])


def test_energy_is_conserved_without_friction_and_torque(fmus):
    """Frictionless, torque-free Panda at tolerance 1e-9: relative drift of K + U below 2e-7 (200 rtol) over
    10 s. CVODE's global error, not a bias: 1.1e-7 with the analytic Jacobian (its Newton iterations), 7e-8
    with difference quotients, of opposite signs."""
    r = Runner(fmus.get(panda().without_limits(), 2, key="panda_free"))  # stops would take energy (e = 0)
    r.initialize(tolerance=1e-9, friction_model="none", **{f"qd0[{i + 1}]": 0.5 for i in range(7)})
    E = []
    for _ in range(10_000):
        r.step(H)
        E.append(r.get("kinetic_energy") + r.get("potential_energy"))
    E = np.array(E)
    scale = max(abs(E[0]), r.get("kinetic_energy"))
    assert np.abs(E - E[0]).max() / scale < 2e-7
    r.close()


def test_bad_parameter_refused_at_end_of_initialization_naming_it(fmus):
    r = Runner(fmus.get(rr(), 2))
    with pytest.raises(FMUError, match=r"link\[2\]\.mass = -1: must be > 0"):
        r.initialize(**{"link[2].mass": -1.0})
    r.close()
    r = Runner(fmus.get(rr(), 3))
    with pytest.raises(FMUError, match=r"link\[1\]\.inertia breaks the triangle inequality"):
        r.initialize(**{"link[1].inertia[1]": 1.0, "link[1].inertia[2]": 1.0, "link[1].inertia[3]": 3.0})
    r.close()


def get_state(r: Runner):  # type: ignore[no-untyped-def]
    return r.fmu.getFMUState() if r.version == 3 else r.fmu.getFMUstate()


def set_state(r: Runner, state) -> None:  # type: ignore[no-untyped-def]
    r._call(r.fmu.setFMUState if r.version == 3 else r.fmu.setFMUstate, state)


@pytest.mark.parametrize("version", [2, 3])
def test_nan_or_inf_input_is_refused_then_the_instance_is_in_error_until_a_state_is_restored(fmus, version):
    """FMI: after Error "the simulation cannot be continued" but by SetFMUState, Reset or FreeInstance."""
    ref = Runner(fmus.get(rr(), version))
    ref.initialize()
    ref.set_tau([0.5, -0.5])
    ref.step(H)
    r = Runner(fmus.get(rr(), version))
    r.initialize()
    saved = get_state(r)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(FMUError, match=r"tau\[2\] = (nan|inf) refused: the value must be finite"):
            r.set_tau([0.0, bad])
        with pytest.raises(FMUError, match=r"DoStep must not be called in state Error"):
            r._call(r.fmu.doStep, 0.0, H)
        set_state(r, saved)
    with pytest.raises(FMUError, match=r"q0\[1\] is a fixed parameter"):
        r.set_values({"q0[1]": 1.0})
    set_state(r, saved)
    r.set_tau([0.5, -0.5])
    r.step(H)
    assert np.array_equal(r.vector("q"), ref.vector("q"))  # bitwise: the refusals left nothing behind
    r.close()
    ref.close()


@pytest.mark.parametrize("version", [2, 3])
def test_wrong_call_order_gives_an_error_status_and_reset_recovers(fmus, version):
    r = Runner(fmus.get(rr(), version))
    with pytest.raises(FMUError, match="DoStep must not be called in state Instantiated"):
        r._call(r.fmu.doStep, 0.0, H)
    with pytest.raises(FMUError, match="must not be called in state Error"):
        r.initialize()
    r.reset()
    r.initialize()
    with pytest.raises(FMUError, match="ExitInitializationMode must not be called in state Step Mode"):
        r._call(r.fmu.exitInitializationMode)
    r.reset()
    r.initialize()
    with pytest.raises(FMUError, match="differs from the FMU's time"):
        r._call(r.fmu.doStep, 5.0, H)
    r.reset()
    r.initialize()
    r.step(H)
    assert r.time == H
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_cvode_failure_is_a_discard_with_flag_and_time_and_the_instance_can_be_restored(fmus, version):
    r = Runner(fmus.get(rr(), version))
    r.initialize(tolerance=1e-8, friction_model="none")
    drive(r, 100)
    state = r.fmu.getFMUState() if version == 3 else r.fmu.getFMUstate()
    t_saved = r.time
    r.set_tau([1e300, 0.0])  # finite, but the motion overflows
    with pytest.raises(FMUError, match=r"discard.*CVODE failed with CV_\w+ \(flag -?\d+\) at t = "):
        r.step(H)
    r.fmu.setFMUState(state) if version == 3 else r.fmu.setFMUstate(state)
    r.time = t_saved
    drive(r, 100, t_saved)  # continues normally
    assert np.all(np.isfinite(r.vector("q")))
    r.close()


@pytest.mark.parametrize("version", [2, 3])
def test_errors_explain_themselves_with_logging_off(fmus, version):
    """Importers often instantiate with loggingOn = false: a Discard or Error still comes with its
    message, while debug messages (friction events) stay silent."""
    r = Runner(fmus.get(rr(), version), logging=False)
    r.initialize(tolerance=1e-8, friction_model="stick_slip")
    drive(r, 200)  # the arm falls: stick and slip events happen, unlogged
    assert r.get("friction_events") > 0 and r.log == []
    r.set_tau([1e300, 0.0])
    with pytest.raises(FMUError, match=r"discard.*CVODE (failed with CV_\w+|lost its step size)"):
        r.step(H)
    assert all(rec.status >= 2 for rec in r.log)
    with pytest.raises(FMUError, match=r"Set(Real|Float64) must not be called in state Step Discarded"):
        r.set_tau([0.0, 0.0])  # FMI 2's stepFailed, FMI 3's Step Discarded: no input, no step
    r.reset()
    r.initialize()
    with pytest.raises(FMUError, match="tau\\[1\\] = nan refused"):
        r.set_tau([float("nan"), 0.0])
    r.close()


def test_input_derivatives_are_checked_apply_to_one_step_and_are_saved_with_the_state(fmus):
    r = Runner(fmus.get(rr(), 2))
    r.initialize(tolerance=1e-8, friction_model="none")
    fn = r.fmu.fmi2SetRealInputDerivatives  # FMPy's wrapper: raises on Error, the FMU's message is in r.log
    vr = (C.c_uint * 1)(r.vr["tau[1]"])
    refused = (
        (vr, 0, 1.0, r"order 0 of tau\[1\] must be >= 1"),
        (vr, 1, float("nan"), r"derivative 1 of tau\[1\] = nan refused"),
        ((C.c_uint * 1)(r.vr["q0[1]"]), 1, 1.0, r"value reference \d+ is not a Real input"),
    )
    start = r.fmu.getFMUstate()
    for refs, order, value, pattern in refused:
        with pytest.raises(Exception, match="status 3"):
            fn(r.fmu.component, refs, 1, (C.c_int * 1)(order), (C.c_double * 1)(value))
        assert re.search(pattern, r.log[-1].message), r.log[-1].message
        r.fmu.setFMUstate(start)  # out of the error state
    fn(r.fmu.component, vr, 1, (C.c_int * 1)(2), (C.c_double * 1)(1.0))  # order 2: ignored with a Warning
    assert r.log[-1].status == 1 and "order > 1 ignored" in r.log[-1].message
    # a derivative extrapolates its input over the next step only, and travels with a saved state
    r.set_tau([1.0, 0.0])
    r.set_tau_derivatives([50.0, -20.0])
    state = r.fmu.getFMUstate()
    r.step(H)
    q_first = r.vector("q")
    r.step(H)  # held: no derivative sent for this step
    q_second = r.vector("q")
    r.fmu.setFMUstate(state)
    r.time = 0.0
    r.step(H)
    np.testing.assert_array_equal(r.vector("q"), q_first)
    r.step(H)
    np.testing.assert_array_equal(r.vector("q"), q_second)
    r.reset()
    r.initialize(tolerance=1e-8, friction_model="none")
    r.set_tau([1.0, 0.0])
    r.step(H)  # no derivatives: a different first step
    assert np.abs(r.vector("q") - q_first).max() > 1e-9
    r.close()
    with pytest.raises(FMUError, match="FMI 2 feature"):
        Runner(fmus.get(rr(), 3)).set_tau_derivatives([0.0, 0.0])


def test_a_step_that_fails_after_friction_events_is_undone(fmus):
    """Joint 1 stops and sticks early in a long step, then CVODE gives up (max_step 1e-7: too much
    work). The Discard undoes the whole step: q, qd, the stick-slip mode and the event count are
    those of the step's start. The instance is then in FMI's Step Discarded state: no doStep until a
    saved state is restored, and a shorter step from there works."""
    r = Runner(fmus.get(rr(), 2))
    params = {"friction_model": "stick_slip", "max_step": 1e-7, "qd0[1]": 1e-3, "qd0[2]": 0.0}
    params.update({f"joint[{i}].{k}": v for i in (1, 2) for k, v in (("coulomb", 5.0), ("static", 50.0))})
    r.initialize(tolerance=1e-8, **params)
    before = (r.vector("q"), r.vector("qd"), r.stuck(), r.get("friction_events"))
    start = r.fmu.getFMUstate()
    with pytest.raises(FMUError, match=r"discard.*CV_TOO_MUCH_WORK"):
        r.step(0.5)
    assert any("joint 1 stops" in rec.message for rec in r.log if rec.category == "logEvents")
    after = (r.vector("q"), r.vector("qd"), r.stuck(), r.get("friction_events"))
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
    assert before[2].tolist() == [False, True] and before[3] == 0
    with pytest.raises(FMUError, match="DoStep must not be called in state Step Discarded"):
        r.step(1e-3)
    r.fmu.setFMUstate(start)
    r.time = 0.0
    r.step(1e-3)  # the instance goes on from the step's start
    assert r.stuck().all() and r.get("friction_events") == 1
    r.close()


def test_a_step_cvode_cannot_start_after_an_input_jump_is_retried_after_a_restart(fmus):
    """The hanging Panda under 20 and 10 N m square waves on joints 2 and 4 at tolerance 1e-12, with BDF: at
    two of the switches CVODE's error test fails down to the smallest step (CV_ERR_FAILURE; the
    correction of its history for the jump is first order, and what is left is too much at 1e-12).
    Restarted at the step's start, the step goes through. The run converges with the tolerance:
    q at 1e-12 is closer to q at 1e-11 (1.8e-9) than q at 1e-11 is to q at 1e-10 (6.6e-9). (Under the
    default, Adams, this run needs no retry.)"""
    from harness.robots.robot import Friction

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05)
    path = fmus.get(panda().without_limits().with_friction(fr), 2, key="panda_stick_slip_free")
    q, retries = {}, {}
    for tol in (1e-10, 1e-11, 1e-12):
        r = Runner(path)
        r.initialize(tolerance=tol, integrator="bdf", **{"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}})
        rows = []
        for k in range(1500):
            tau = np.zeros(7)
            tau[1], tau[3] = (20.0 if (k // 50) % 2 else -20.0), (10.0 if (k // 30) % 2 else -10.0)
            r.set_tau(tau)
            r.step(H)
            rows.append(r.vector("q"))
        q[tol], retries[tol] = np.array(rows), sum("step retried after a restart" in x.message for x in r.log)
        r.close()
    assert retries[1e-12] >= 1
    d_fine, d_coarse = np.abs(q[1e-12] - q[1e-11]).max(), np.abs(q[1e-11] - q[1e-10]).max()
    assert d_fine < 0.5 * d_coarse and d_fine < 1e-8


@pytest.mark.parametrize("inputs", ["tau", "wrench"])
def test_held_inputs_that_jump_are_absorbed_into_cvodes_history(fmus, inputs):
    """Held inputs jump at every communication point; the FMU adds h (0, M_FF^-1 dtau) to the first
    derivative in CVODE's history there (dtau = J^T dw for the wrench inputs). The hanging Panda for
    3 s under held sinusoids, torques or a tool wrench, at tolerance 1e-6: q agrees with a run at
    1e-10 to 4e-5 (9.2e-4 and 1.1e-3 without the correction), in about 1.1 CVODE steps per
    communication step (2.3 and 1.5 without), and the correction ran at nearly every point."""
    from harness.robots.robot import Friction

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05)
    path = fmus.get(panda().without_limits().with_friction(fr), 2, key="panda_stick_slip_free")
    amp, phase = np.array([0.5, 6, 0.5, 4, 0.5, 1.5, 0.5]), 0.7 * np.arange(7)

    def drive(t: float, r: Runner) -> np.ndarray:
        if inputs == "tau":
            return amp * np.sin(2 * t + phase)
        r.set_values({"f_ext[1]": 8 * np.sin(2 * t), "f_ext[2]": 5 * np.cos(3 * t), "n_ext[3]": 0.5 * np.sin(5 * t)})
        return np.zeros(7)

    params = {"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}}
    q, stats = {}, {}
    for tol in (1e-6, 1e-10):
        _, out, r = simulate(path, 3.0, H, tau=drive, tolerance=tol, **params)
        q[tol], stats[tol] = out["q"], r.statistics()
        r.close()
    assert np.ptp(q[1e-10], axis=0).max() > 1.0  # it swings
    assert np.abs(q[1e-6] - q[1e-10]).max() < 1e-4
    s = stats[1e-6]
    assert s["steps"] < 1.25 * 3000
    assert s["input_jumps"] > 3000 - s["reinits"] - 30


def test_a_fast_arm_takes_the_held_inputs_response_from_its_last_aba_call(fmus):
    """Where q outruns M_FF's factor (0.01 in a few points), the FMU takes the held inputs' response
    M^-1 dtau from the articulated inertias of CVODE's last right-hand side (manip_aba_response) instead of
    factoring M. The Panda without gravity, viscous friction 1 N m s/rad, held sinusoids of up to 30 N m:
    its joints reach 30 rad/s. At tolerance 1e-6, q agrees with a run at 1e-10 to 1.5e-3 (6.9e-4 measured),
    in under 1.25 CVODE steps per communication step (2,065 in 2,000; Adams hands over to Newton at 39 ms). The
    step count tells a wrong response: 9.2x as many steps without it, 3.5x with it 10 % short, 6.8x with it 50 %
    long."""
    from harness.robots.robot import Friction

    fr = Friction(viscous=1.0, coulomb=0.0, static=0.0, stribeck_velocity=0.0)
    path = fmus.get(panda().without_limits().with_friction(fr), 2, key="panda_viscous_1")
    amp, phase = np.array([30.0, 30, 20, 20, 5, 5, 2]), 0.7 * np.arange(7)
    q, stats = {}, {}
    for tol in (1e-6, 1e-10):
        _, out, r = simulate(path, 2.0, H, tau=lambda t, r: amp * np.sin(2 * t + phase), tolerance=tol,
                             friction_model="smooth", **{"gravity[3]": 0.0})  # fmt: skip
        q[tol], stats[tol] = out["q"], r.statistics()
        r.close()
    assert (np.abs(np.diff(q[1e-10], axis=0)) / H).max() > 25.0  # fast: 0.01 rad in under half a millisecond
    assert np.abs(q[1e-6] - q[1e-10]).max() < 1.5e-3
    s = stats[1e-6]
    assert s["steps"] < 1.25 * 2000
    assert s["aba_responses"] > 0.9 * s["input_jumps"] > 0.9 * 1990


def test_the_default_integrator_is_adams_as_accurate_as_bdf_in_fewer_steps(fmus):
    """The Co-Simulation integrates with CVODE's Adams-Moulton method unless `integrator` is bdf
    (docs/fmu.md): between its events the arm is not stiff, and Adams (orders up to 12) takes fewer steps
    than BDF (up to 5) at the same tolerance, as accurately. The hanging Panda of the test above for 3 s,
    against runs at tolerance 1e-11 (Adams and BDF agree there to 4.6e-8): at 1e-6 the run without the
    parameter equals the Adams run bitwise, and Adams's error is within BDF's (2.2e-5 and 3.6e-5). The
    open-loop Panda's first second (3 N m sinusoids under gravity): 1,580 steps against BDF's 1,727."""
    from harness.robots.robot import Friction

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05)
    path = fmus.get(panda().without_limits().with_friction(fr), 2, key="panda_stick_slip_free")
    hanging = {"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}}
    amp, phase = np.array([0.5, 6, 0.5, 4, 0.5, 1.5, 0.5]), 0.7 * np.arange(7)

    def run(stop: float, tol: float, params: dict, amp: np.ndarray, **integrator: str) -> tuple[np.ndarray, int]:
        _, out, r = simulate(path, stop, H, tau=lambda t, r: amp * np.sin(2 * t + phase), tolerance=tol,
                             **params, **integrator)  # fmt: skip
        steps = r.statistics()["steps"]
        r.close()
        return out["q"], steps

    ref_adams, ref_bdf = (run(3.0, 1e-11, hanging, amp, integrator=k)[0] for k in ("adams", "bdf"))
    assert np.abs(ref_adams - ref_bdf).max() < 1e-6
    default, _ = run(3.0, 1e-6, hanging, amp)
    adams, _ = run(3.0, 1e-6, hanging, amp, integrator="adams")
    bdf, _ = run(3.0, 1e-6, hanging, amp, integrator="bdf")
    np.testing.assert_array_equal(default, adams)
    err_adams, err_bdf = np.abs(adams - ref_bdf).max(), np.abs(bdf - ref_bdf).max()
    assert err_adams <= err_bdf and err_adams < 5e-5, (err_adams, err_bdf)
    q0 = dict(zip((f"q0[{i + 1}]" for i in range(7)), panda().q0, strict=True))
    falling = {"gravity[3]": -9.81, **q0}
    steps = {k: run(1.0, 1e-6, falling, np.full(7, 3.0), integrator=k)[1] for k in ("adams", "bdf")}
    assert steps["adams"] < 0.95 * steps["bdf"], steps


def test_adams_iterates_without_a_jacobian_until_the_arm_is_stiff(fmus):
    """Adams solves its corrector by fixed-point iteration, with neither Jacobian nor LU, and hands over to
    Newton on the analytic Jacobian where its mean step h and the arm's damping rate rho = |M_FF^-1 D_F|_inf
    (D, the friction's slope d tau_f / d qd) make h rho large: there fixed-point iteration needs many more
    steps (docs/fmu.md). The open-loop Panda's first second (3 N m sinusoids under gravity): no Jacobian, no
    LU and no switch, in 1,580 steps and 1,651 iterations. The hanging Panda with viscous friction of
    300 N m s/rad on every joint (rho ~ 6e3 1/s): Adams switches to Newton in its first 10 ms (at 8 ms), then
    takes fewer steps than BDF (2,727 against 3,601), as accurately against a BDF run at 1e-10 (7.6e-8 and
    7.4e-8). With fixed-point iteration throughout it takes 5,012 steps, and the test fails."""
    from harness.robots.robot import Friction

    def run(path, stop: float, tol: float, params: dict, amp: np.ndarray, **integrator: str) -> tuple:
        phase = 0.7 * np.arange(7)
        _, out, r = simulate(path, stop, H, tau=lambda t, r: amp * np.sin(2 * t + phase), tolerance=tol,
                             **params, **integrator)  # fmt: skip
        log = [rec.message for rec in r.log if "Adams continues" in rec.message]
        stats = r.statistics()
        r.close()
        return out["q"], stats, log

    fr = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05)
    path = fmus.get(panda().without_limits().with_friction(fr), 2, key="panda_stick_slip_free")
    falling = {"gravity[3]": -9.81, **dict(zip((f"q0[{i + 1}]" for i in range(7)), panda().q0, strict=True))}
    _, s, log = run(path, 1.0, 1e-6, falling, np.full(7, 3.0))
    assert s["jac_evals"] == s["lu_setups"] == s["solver_switches"] == 0 and log == [], (s, log)
    assert s["newton_iters"] < 1.1 * s["steps"]  # one iteration a step, mostly

    stiff = panda().without_limits().with_friction(Friction(viscous=300.0, coulomb=0.8, static=1.2,
                                                            stribeck_velocity=0.05))  # fmt: skip
    path = fmus.get(stiff, 2, key="panda_viscous_300")
    hanging = {"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}}
    amp = np.array([0.5, 6, 0.5, 4, 0.5, 1.5, 0.5])
    ref, _, _ = run(path, 1.0, 1e-10, hanging, amp, integrator="bdf")
    adams, sa, log = run(path, 1.0, 1e-6, hanging, amp)
    bdf, sb, _ = run(path, 1.0, 1e-6, hanging, amp, integrator="bdf")
    assert sa["solver_switches"] == 1 and len(log) == 1 and "Newton" in log[0], log
    assert float(re.search(r"t = ([0-9.e-]+)", log[0]).group(1)) < 0.01, log
    assert sa["steps"] < sb["steps"] and sa["lu_setups"] > 0, (sa, sb)
    err_adams, err_bdf = np.abs(adams - ref).max(), np.abs(bdf - ref).max()
    assert err_adams < 1.5 * err_bdf and err_adams < 2e-7, (err_adams, err_bdf)
