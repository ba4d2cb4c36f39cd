"""Serialized FMU states are untrusted bytes (importers keep them on disk and send them between
processes): every corruption is refused with Error and a message before it touches the instance;
restoring a good state then continues as if nothing had happened. The format (version 2): a 32-byte
header ("MNPS", version, n, FMI state, friction events, GUID hash, CRC-32 of the other bytes, number
of parameters), then t, the data and every parameter."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from harness.fmu.runner import Runner
from harness.robots.presets import preset

HEADER = 32


def crc_of(data: bytes) -> int:
    """The format's CRC-32 (zlib's, the IEEE polynomial) over the state with its CRC field zeroed."""
    return zlib.crc32(data[:24] + b"\0\0\0\0" + data[28:])


def resealed(data: bytes) -> bytes:
    return data[:24] + struct.pack("<I", crc_of(data)) + data[28:]


def started(fmus, name: str = "rr", version: int = 2) -> Runner:
    r = Runner(fmus.get(preset(name), version))
    r.initialize()
    r.set_tau(np.full(r.n, 0.7))
    for _ in range(20):
        r.step(1e-3)
    return r


def serialize(r: Runner) -> bytes:
    f = r.fmu
    if r.version == 2:
        return bytes(f.serializeFMUstate(f.getFMUstate()))
    return bytes(f.serializeFMUState(f.getFMUState()))


def deserialize_and_set(r: Runner, data: bytes) -> None:
    f = r.fmu
    if r.version == 2:
        f.setFMUstate(f.deSerializeFMUstate(data))
    else:
        f.setFMUState(f.deserializeFMUState(data))


def driven(r: Runner, k0: int, steps: int, amp: float | np.ndarray) -> np.ndarray:
    """q after each of `steps` 1 ms steps from step k0, under the torques amp sin(2 t + 0.7 i) at t = k0 ms on."""
    phase = 0.7 * np.arange(r.n)
    out = []
    for k in range(k0, k0 + steps):
        r.set_tau(amp * np.sin(2e-3 * k + phase))
        r.step(1e-3)
        out.append(r.vector("q"))
    return np.array(out)


def continuation(r: Runner, steps: int = 30) -> np.ndarray:
    out = []
    for _ in range(steps):
        r.step(1e-3)
        out.append(r.vector("q"))
    return np.array(out)


@pytest.mark.parametrize("version", [2, 3])
def test_a_state_round_trips_through_its_bytes_bitwise(fmus, version):
    r = started(fmus, version=version)
    data = serialize(r)
    assert data[:4] == b"MNPS" and struct.unpack_from("<I", data, 24)[0] == crc_of(data)
    t0 = r.time
    first = continuation(r)
    r.time = t0
    deserialize_and_set(r, data)
    np.testing.assert_array_equal(continuation(r), first)


def test_a_state_restored_into_another_instance_continues_bitwise_like_the_one_that_saved_it(fmus):
    """An instance with its own history restores a state that another one saved, and both continue bitwise
    the same: the save restarts torque_response's history (M's factor and its span) as the restore does. The
    frictionless Panda without gravity under held 0.01 N m sinusoids (q moves less than 0.01, so without the
    restart the saving instance would go on with the factor from its first points); the second instance first
    held it at rest, with constant inputs (no factor). Without the restart 1,393 of the 1,400 values differ."""
    path = fmus.get(preset("panda").without_limits(), 2, key="panda_free")
    run = driven
    a, b = Runner(path), Runner(path)
    for r in (a, b):
        r.initialize(tolerance=1e-6, friction_model="none", **{"gravity[3]": 0.0})
    run(a, 0, 200, 0.01)
    data = serialize(a)
    first = run(a, 200, 200, 0.01)
    run(b, 0, 200, 0.0)  # its own history: at rest, no input jumps
    deserialize_and_set(b, data)
    np.testing.assert_array_equal(run(b, 200, 200, 0.01), first)


def test_a_state_saved_while_adams_iterates_by_newton_continues_bitwise_in_another_instance(fmus):
    """A stiff arm's Adams iterates by Newton (docs/fmu.md); a save and a restore both restart it with
    fixed-point iteration and its next stiffness check FMU_STIFF_STEPS steps on, so the two instances continue
    bitwise the same. The hanging Panda with viscous friction of 300 N m s/rad: the saving instance switched
    to Newton in its first 10 ms, the restoring one ran without friction's stiffness (viscous 0.05) first."""
    from harness.robots.robot import Friction

    def arm(viscous: float) -> Runner:
        robot = preset("panda").without_limits().with_friction(
            Friction(viscous=viscous, coulomb=0.8, static=1.2, stribeck_velocity=0.05))  # fmt: skip
        r = Runner(fmus.get(robot, 2, key=f"panda_viscous_{viscous:g}"))
        r.initialize(tolerance=1e-6, **{"gravity[3]": 9.81, **{f"q0[{i + 1}]": 0.0 for i in range(7)}})
        return r

    amp = np.array([0.5, 6, 0.5, 4, 0.5, 1.5, 0.5])

    def run(r: Runner, k0: int, steps: int) -> np.ndarray:
        return driven(r, k0, steps, amp)

    a = arm(300.0)
    run(a, 0, 100)
    assert a.statistics()["solver_switches"] == 1  # Newton now
    data, t_saved = serialize(a), a.time
    first = run(a, 100, 100)
    assert a.statistics()["solver_switches"] == 2  # the save's restart went back to fixed point, and stiff again
    b = Runner(a.path)
    b.initialize(tolerance=1e-6, **{"gravity[3]": 9.81, **{f"joint[{i + 1}].viscous": 0.05 for i in range(7)}})
    run(b, 0, 50)
    deserialize_and_set(b, data)
    b.time = t_saved
    np.testing.assert_array_equal(run(b, 100, 100), first)


def refused(r: Runner, data: bytes, name: str = "") -> str:
    before = len(r.log)
    with pytest.raises(FMICallException):
        deserialize_and_set(r, data)
    messages = " ".join(rec.message for rec in r.log[before:])
    assert "DeserializeFMUState" in messages or "SetFMUState" in messages, (name, messages)
    return messages


@pytest.mark.parametrize("version", [2, 3])
def test_corrupted_truncated_and_foreign_states_are_refused_and_a_good_state_restores_the_instance(fmus, version):
    # the other FMU first: FMPy's FMI 2 logger proxy is process-wide, the last instance gets the messages
    foreign = serialize(started(fmus, "rp", version))  # 2 joints too: only its GUID tells
    r = started(fmus, version=version)
    data = serialize(r)
    t0 = r.time
    reference = continuation(r, 10)
    r.time = t0
    deserialize_and_set(r, data)  # back to t0
    rng = np.random.default_rng(7)
    cases: dict[str, bytes] = {}
    for k in range(300):  # a few bytes flipped anywhere
        b = bytearray(data)
        for pos in rng.choice(len(b), size=int(rng.integers(1, 4)), replace=False):
            b[pos] ^= int(rng.integers(1, 256))
        cases[f"flip{k}"] = bytes(b)
    for cut in (0, 1, 4, HEADER - 1, HEADER, len(data) // 2, len(data) - 1):
        cases[f"cut{cut}"] = data[:cut]
    cases["longer"] = data + b"\0"
    cases["version"] = resealed(data[:4] + struct.pack("<I", 2) + data[8:])  # format 2 had no stop modes
    cases["parameter count"] = resealed(data[:28] + struct.pack("<I", 1) + data[32:])
    cases["n"] = resealed(data[:8] + struct.pack("<I", 3) + data[12:])
    cases["fmi state"] = resealed(data[:12] + struct.pack("<I", 7) + data[16:])
    cases["events"] = resealed(data[:16] + struct.pack("<i", -1) + data[20:])
    q = HEADER + 8
    cases["nan q"] = resealed(data[:q] + struct.pack("<d", float("nan")) + data[q + 8 :])
    cases["inf t"] = resealed(data[:HEADER] + struct.pack("<d", float("inf")) + data[HEADER + 8 :])
    d = HEADER + 8 + 2 * 2 * 8  # dir[1] of the 2-joint arm
    cases["dir"] = resealed(data[:d] + struct.pack("<d", 0.5) + data[d + 8 :])
    a = HEADER + 8 + (7 * 2 + 12) * 8  # at_limit[1]
    cases["at_limit"] = resealed(data[:a] + struct.pack("<d", 2.0) + data[a + 8 :])
    cases["limit events"] = resealed(data[: a + 16] + struct.pack("<d", -1.0) + data[a + 24 :])
    cases["other FMU"] = foreign
    reasons = set()
    for name, bad in cases.items():
        msg = refused(r, bad, name)
        reasons.add(msg.split(":")[-1].strip())
        assert r.time == t0, name
    assert {
        "the checksum does not match (corrupted)",
        "it is the state of another FMU (its GUID differs)",
        "a stop's mode is out of range",
        "the limit event count is not a count",
    } <= reasons
    with pytest.raises(FMICallException):  # FMI: after an Error, no step until a state is restored
        r.fmu.doStep(r.time, 1e-3)
    deserialize_and_set(r, data)
    np.testing.assert_array_equal(continuation(r, 10), reference)  # nothing refused touched the instance


@pytest.mark.parametrize("version", [2, 3])
def test_a_state_carries_its_parameters_through_a_reset(fmus, version):
    """A state saved with a 2 kg link continues with it after Reset and a 1 kg set: bitwise the run that
    never reset (the FMI state is "everything needed to continue", parameters included)."""
    path = fmus.get(preset("rr"), version)
    r = Runner(path)
    r.initialize(**{"link[2].mass": 2.0})
    r.set_tau(np.full(r.n, 0.3))
    for _ in range(5):
        r.step(1e-3)
    data = serialize(r)
    t0 = r.time
    reference = continuation(r)
    r.reset()
    r.initialize(**{"link[2].mass": 1.0})
    r.step(1e-3)
    r.time = t0
    deserialize_and_set(r, data)
    assert r.get("link[2].mass") == 2.0
    np.testing.assert_array_equal(continuation(r), reference)
    r.reset()  # and into a fresh instance, before its initialization
    deserialize_and_set(r, data)
    r.time = t0
    np.testing.assert_array_equal(continuation(r), reference)
