"""FMI call sequences fuzzed against the standard's Co-Simulation and Model Exchange state tables
(tests/fmi_fuzz.py): 50,000 calls per FMI version here, again over the ASan/UBSan build in `make test-asan`,
and millions in `make fuzz`.
A crash or a sanitizer report ends the process; a status the tables do not allow is a violation."""

from __future__ import annotations

import pytest

from harness.robots.presets import rr
from tests.fmi_fuzz import fuzz


@pytest.mark.parametrize("version", [2, 3])
def test_random_call_sequences_get_only_the_statuses_the_state_tables_allow(fmus, version):
    rep = fuzz(fmus.get(rr(), version), calls=50_000, seed=20261216 + version)
    assert rep.violations == [], rep.violations[:10]
    assert rep.calls >= 50_000 and rep.sequences > 100
    # the walk reached every state of both interfaces (Model Exchange's Event and Continuous-Time Modes),
    # discarded steps, and refused corrupted serialized states
    assert set(rep.states) == set("INSDTEVC") and rep.states["C"] > 100, rep.states
    assert rep.statuses[2] > 0 and rep.deserialized_bad > 100
