"""The arm FMU's model structure: its continuous states, their derivatives and the dependencies of every
unknown, for modelDescription.xml (FMI 2.0 and 3.0, Model Exchange and Co-Simulation alike).

States x = (q, qd): qd[i] is der(q[i]) and qdd[i] is der(qd[i]) (the `derivative` attribute). The unknowns
depend on (fmu_src/fmu/derivatives.c differentiates them):
  q[i], qd[i]                 themselves (the states)
  qdd[i], tau_friction[i],    every state and every input (the forward dynamics, and the reactions of the
  tau_limit[i]                locked joints)
  p_tool, quat_tool           q;  kinetic_energy: q, qd;  potential_energy: q
  Integer and Boolean outputs change at events only: no continuous dependency
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol


class _Var(Protocol):
    vr: int
    name: str
    type: str
    causality: str


@dataclass(frozen=True)
class Dependency:
    on: tuple[int, ...]  # value references of the knowns (states and inputs)
    kinds: tuple[str, ...]  # dependenciesKind, one per known


def base(name: str) -> str:
    return name.split("[", 1)[0]


def derivative_of(variables: Sequence[_Var]) -> dict[int, int]:
    """{vr of a state derivative: vr of its state}: qd[i] -> q[i], qdd[i] -> qd[i]."""
    by_name = {v.name: v.vr for v in variables}
    out = {}
    for v in variables:
        b, _, idx = v.name.partition("[")
        if v.causality == "output" and b in ("qd", "qdd"):
            out[v.vr] = by_name[("q" if b == "qd" else "qd") + "[" + idx]
    return out


def dependencies(v: _Var, variables: Sequence[_Var]) -> Dependency:
    q = tuple(x.vr for x in variables if x.causality == "output" and base(x.name) == "q")
    qd = tuple(x.vr for x in variables if x.causality == "output" and base(x.name) == "qd")
    inputs = tuple(x.vr for x in variables if x.causality == "input")
    b = base(v.name)
    if v.type != "Real":
        return Dependency((), ())
    if b in ("q", "qd"):
        return Dependency((v.vr,), ("constant",))
    if b in ("qdd", "tau_friction", "tau_limit"):
        on = q + qd + inputs
    elif b in ("p_tool", "quat_tool", "potential_energy"):
        on = q
    elif b == "kinetic_energy":
        on = q + qd
    else:
        raise ValueError(f"no dependencies known for {v.name}")
    return Dependency(on, ("dependent",) * len(on))
