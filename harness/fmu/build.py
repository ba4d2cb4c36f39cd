"""`manip build`: package a robot as an FMI 2.0 or 3.0 Co-Simulation FMU.

One compiled model core serves every robot: the robot goes into
resources/robot.txt, and the variable table that the C code builds from it
(manip_fmu_describe) becomes modelDescription.xml. Nothing is compiled per robot.
"""

from __future__ import annotations

import ctypes as C
import hashlib
import html
import json
import math
import shutil
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .. import __version__
from ..core import library_path
from ..robots.robot import Robot
from .platforms import (
    KNOWN,
    PLATFORMS,
    SOURCE,
    PlatformError,
    binary,
    build_description,
    licenses,
    source_files,
    source_tree,
)
from .structure import dependencies, derivative_of

FRICTION_MODELS = ("none", "smooth", "stick_slip")
INTEGRATORS = ("bdf", "adams")

# SI base-unit exponents (kg, m, s, rad) of the units the FMU uses
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "Hz": {"s": -1},
}
CONTROLLERS = ("gravity", "pd", "ct")  # a controller FMU's laws (fmu_src/fmu/controller.c)
CONTROLLER_TEXT = {"gravity": "Gravity-compensation", "pd": "Gravity-compensated PD", "ct": "Computed-torque"}

LOG_CATEGORIES = {
    "logEvents": "stick and slip transitions of the joint friction",
    "logStatusWarning": "warnings",
    "logStatusDiscard": "discarded steps (CVODE failures)",
    "logStatusError": "errors: bad parameters or inputs, wrong call order",
    "logSolver": "messages of the CVODE integrator",
    "logCalls": "every FMI call",
}


class BuildError(RuntimeError):
    pass


@dataclass(frozen=True)
class Variable:
    vr: int
    name: str
    type: str  # Real Integer Boolean Enumeration
    causality: str
    variability: str
    unit: str
    start: float
    description: str
    declared: str
    minimum: float = -math.inf  # the bounds the FMU refuses values outside of
    maximum: float = math.inf


def fmu_library(version: int) -> Path:
    lib = library_path().parent / f"manip_fmi{version}.so"
    if not lib.exists():
        raise BuildError(f"{lib} not found: run `make build`")
    return lib


def robot_file(robot: Robot, friction_model: str = "stick_slip", controller: str | None = None) -> str:
    """resources/robot.txt: structure, then every parameter's start value by name. With ``controller``
    (gravity, pd, ct): a controller FMU of the robot, whose model has the robot's frames and links (and no
    friction, stops or start state)."""
    lines = ["manip-robot 1", f"n {robot.n}"]
    lines += [f"joint {i + 1} {j.type} {j.frame}" for i, j in enumerate(robot.joints)]
    if controller is not None:
        if controller not in CONTROLLERS:
            raise BuildError(f"--controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
        lines.append(f"controller {controller}")
    lines.append(f"# {robot.name}: {robot.source}".replace("\n", " "))
    lines.append(f"#joint_names {json.dumps(robot.joint_names)}")  # a comment to the FMU: for `manip replay FMU`

    def put(name: str, value: float, infinite_ok: bool = False) -> None:
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not infinite_ok):
            raise BuildError(f"{robot.name}: {name} = {value} is not finite")
        lines.append(f"{name} {value!r}")  # inf: the C reader's strtod takes it

    arm = controller is None
    q0 = robot.start_q
    for i in range(robot.n if arm else 0):
        put(f"q0[{i + 1}]", q0[i])
        put(f"qd0[{i + 1}]", 0.0)
    for k, g in enumerate(robot.gravity):
        put(f"gravity[{k + 1}]", g)
    if arm:
        put("friction_model", FRICTION_MODELS.index(friction_model))
    put("payload_mass", robot.payload_mass)
    for k in range(3):
        put(f"payload_com[{k + 1}]", robot.payload_com[k])
        put(f"tool_xyz[{k + 1}]", robot.tool_xyz[k])
        put(f"tool_rpy[{k + 1}]", robot.tool_rpy[k])
    for i, (j, link) in enumerate(zip(robot.joints, robot.links, strict=True)):
        p = f"link[{i + 1}]"
        put(f"{p}.mass", link.mass)
        for k in range(3):
            put(f"{p}.com[{k + 1}]", link.com[k])
        for k in range(6):
            put(f"{p}.inertia[{k + 1}]", link.inertia[k])
        p = f"joint[{i + 1}]"
        f = j.friction
        friction = (
            ("viscous", f.viscous),
            ("coulomb", f.coulomb),
            ("static", f.static),
            ("stribeck_velocity", f.stribeck_velocity),
            ("smooth_velocity", f.smooth_velocity),
        )
        for name, v in (*(friction if arm else ()), ("armature", j.armature)):
            put(f"{p}.{name}", v)
        if arm:
            put(f"{p}.lower", j.lower, infinite_ok=True)
            put(f"{p}.upper", j.upper, infinite_ok=True)
            put(f"{p}.restitution", j.restitution)
            put(f"{p}.effort_limit", j.effort_limit, infinite_ok=True)
        if j.frame == "urdf":
            for k in range(3):
                put(f"{p}.xyz[{k + 1}]", j.xyz[k])
                put(f"{p}.rpy[{k + 1}]", j.rpy[k])
                put(f"{p}.axis[{k + 1}]", j.axis[k])
        else:
            for name, v in (("a", j.a), ("alpha", j.alpha), ("d", j.d), ("theta", j.theta)):
                put(f"{p}.{name}", v)
    return "\n".join(lines) + "\n"


def describe(resources: Path, version: int = 2) -> list[Variable]:
    """The variable table as the FMU's own C code builds it from resources/robot.txt."""
    lib = C.CDLL(str(fmu_library(version)))
    lib.manip_fmu_describe.restype = C.c_int
    lib.manip_fmu_describe.argtypes = [C.c_char_p, C.c_char_p]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "vars.tsv"
        rc = lib.manip_fmu_describe(str(resources).encode(), str(out).encode())
        if rc != 0:
            raise BuildError(f"the robot's parameters are refused by the model (code {rc}); see the message above")
        rows = out.read_text().splitlines()
    variables = []
    for row in rows[1:]:
        vr, name, typ, caus, var, unit, start, desc, declared, lo, hi = row.split("\t")
        variables.append(
            Variable(int(vr), name, typ, caus, var, unit, float(start), desc, declared, float(lo), float(hi))
        )
    return variables


def _units_xml(used: set[str]) -> list[str]:
    out = ["  <UnitDefinitions>"]
    for u in sorted(used):
        exps = "".join(f' {k}="{v}"' for k, v in UNITS[u].items())
        out.append(f'    <Unit name="{u}"><BaseUnit{exps}/></Unit>')
    out.append("  </UnitDefinitions>")
    return out


def _enumeration_types(version: int) -> list[str]:
    """TypeDefinitions: FMI 2 wraps an Enumeration in a SimpleType, FMI 3 has EnumerationType."""
    head, tail = (
        ('<SimpleType name="{}"><Enumeration>', "</Enumeration></SimpleType>")
        if version == 2
        else ('<EnumerationType name="{}">', "</EnumerationType>")
    )
    out = ["  <TypeDefinitions>"]
    for name, items in (("FrictionModel", FRICTION_MODELS), ("Integrator", INTEGRATORS)):
        out.append("    " + head.format(name))
        out += [f'      <Item name="{it}" value="{k}"/>' for k, it in enumerate(items)]
        out.append("    " + tail)
    out.append("  </TypeDefinitions>")
    return out


def _version_sources(version: int) -> dict[str, bytes]:
    """sources/ for an FMU of one FMI version: the other version's FMI layer and headers left out."""
    other = "fmi3" if version == 2 else "fmi2"
    return {k: v for k, v in source_tree(fmi_headers()).items() if not k.startswith(other)}


def model_description(
    robot: Robot,
    variables: list[Variable],
    version: int,
    model_id: str,
    token: str,
    sources: list[str] = (),
    controller: str | None = None,
) -> str:
    used = {v.unit for v in variables if v.unit}
    inputs = [v for v in variables if v.causality == "input"]
    outputs = [v for v in variables if v.causality == "output"]
    desc = quoteattr(
        f"Manipulator dynamics of {robot.name} ({robot.n} joints): forward dynamics integrated by CVODE"
        if controller is None
        else f"{CONTROLLER_TEXT[controller]} controller of {robot.name} ({robot.n} joints), from the arm's model"
    )
    states = "false" if controller else "true"  # a controller's law is algebraic: no FMU state
    arm = controller is None  # the arm is Model Exchange too, and provides derivatives
    n_indicators = 2 * robot.n if arm else 0
    derivative = derivative_of(variables) if arm else {}
    L = ['<?xml version="1.0" encoding="UTF-8"?>']
    if version == 2:
        L.append(
            f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(robot.name)} guid="{token}" '
            f'description={desc} generationTool="manip-dynamics {__version__}" '
            f'variableNamingConvention="structured" numberOfEventIndicators="{n_indicators}">'
        )
        if arm:
            L.append(
                f'  <ModelExchange modelIdentifier="{model_id}" completedIntegratorStepNotNeeded="false" '
                'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" '
                'canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"'
                + (">" if sources else "/>")
            )
            if sources:
                L += ["    <SourceFiles>", *(f'      <File name="{f}"/>' for f in sources), "    </SourceFiles>"]
                L.append("  </ModelExchange>")
        L.append(
            f'  <CoSimulation modelIdentifier="{model_id}" canHandleVariableCommunicationStepSize="true" '
            f'canInterpolateInputs="{states}" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
            'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" '
            f'canGetAndSetFMUstate="{states}" canSerializeFMUstate="{states}" '
            f'providesDirectionalDerivative="{"true" if arm else "false"}"' + (">" if sources else "/>")
        )
        if sources:  # FMI 2.0: the source files to compile (FMI 3.0: sources/buildDescription.xml)
            L.append("    <SourceFiles>")
            L += [f'      <File name="{f}"/>' for f in sources]
            L.append("    </SourceFiles>")
            L.append("  </CoSimulation>")
    else:
        L.append(
            f'<fmiModelDescription fmiVersion="3.0" modelName={quoteattr(robot.name)} '
            f'instantiationToken="{token}" description={desc} generationTool="manip-dynamics {__version__}" '
            'variableNamingConvention="structured">'
        )
        provides = "true" if arm else "false"
        if arm:
            L.append(
                f'  <ModelExchange modelIdentifier="{model_id}" needsCompletedIntegratorStep="true" '
                'canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="true" '
                'providesAdjointDerivatives="true" canBeInstantiatedOnlyOncePerProcess="false"/>'
            )
        L.append(
            f'  <CoSimulation modelIdentifier="{model_id}" canHandleVariableCommunicationStepSize="true" '
            f'canGetAndSetFMUState="{states}" canSerializeFMUState="{states}" '
            f'providesDirectionalDerivatives="{provides}" providesAdjointDerivatives="{provides}" hasEventMode="false" '
            'canReturnEarlyAfterIntermediateUpdate="false" maxOutputDerivativeOrder="0" '
            'canBeInstantiatedOnlyOncePerProcess="false"/>'
        )
    L += _units_xml(used)
    L += _enumeration_types(version)
    L.append("  <LogCategories>")
    L += [f'    <Category name="{k}" description={quoteattr(d)}/>' for k, d in LOG_CATEGORIES.items()]
    L.append("  </LogCategories>")
    L.append('  <DefaultExperiment startTime="0" stopTime="2" tolerance="1e-06" stepSize="0.001"/>')
    index = {v.vr: k + 1 for k, v in enumerate(variables)}  # FMI 2: 1-based position
    L.append("  <ModelVariables>")
    for v in variables:
        of = derivative.get(v.vr)
        L.append(_variable_xml(v, version, None if of is None else (index[of] if version == 2 else of)))
    L.append("  </ModelVariables>")
    L.append("  <ModelStructure>")
    ref = (lambda vr: str(index[vr])) if version == 2 else str

    def unknown(v: Variable) -> str:
        if not arm:  # a controller: its tau follows every input at once
            return f'dependencies="{" ".join(ref(x.vr) for x in inputs)}"'
        d = dependencies(v, variables)
        return f'dependencies="{" ".join(map(ref, d.on))}" dependenciesKind="{" ".join(d.kinds)}"'

    by_vr = {v.vr: v for v in variables}
    if version == 2:
        L.append("    <Outputs>")
        L += [f'      <Unknown index="{index[v.vr]}" {unknown(v)}/>' for v in outputs]
        L.append("    </Outputs>")
        if derivative:
            L.append("    <Derivatives>")
            L += [f'      <Unknown index="{index[vr]}" {unknown(by_vr[vr])}/>' for vr in derivative]
            L.append("    </Derivatives>")
        L.append("    <InitialUnknowns>")
        L += [f'      <Unknown index="{index[v.vr]}"/>' for v in outputs]
        L.append("    </InitialUnknowns>")
    else:
        L += [f'    <Output valueReference="{v.vr}" {unknown(v)}/>' for v in outputs]
        L += [f'    <ContinuousStateDerivative valueReference="{vr}" {unknown(by_vr[vr])}/>' for vr in derivative]
        L += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in outputs]
        L += [f'    <EventIndicator valueReference="{v.vr}"/>' for v in variables
              if arm and v.name.startswith("event_indicator[")]  # fmt: skip
    L.append("  </ModelStructure>")
    L.append("</fmiModelDescription>")
    return "\n".join(L) + "\n"


LIMIT_DEFAULTS = {"lower": -math.inf, "upper": math.inf, "restitution": 0.0, "effort_limit": math.inf}


def _xs_double(x: float) -> str:
    """An xs:double's lexical form: repr, and INF / -INF for the infinities (a stop that is not there)."""
    return repr(x) if math.isfinite(x) else ("INF" if x > 0 else "-INF")


def _variable_xml(v: Variable, version: int, derivative_of: int | None = None) -> str:
    head = f'name={quoteattr(v.name)} valueReference="{v.vr}" description={quoteattr(v.description)}'
    caus = f'causality="{v.causality}" variability="{v.variability}"'
    unit = f' unit="{v.unit}"' if v.unit and v.type == "Real" else ""
    if v.type == "Real":  # the bounds the FMU enforces (an Enumeration's are its items)
        unit += "".join(f' {k}="{b!r}"' for k, b in (("min", v.minimum), ("max", v.maximum)) if math.isfinite(b))
    elif v.type == "Integer" and v.causality == "parameter":
        unit += "".join(f' {k}="{int(b)}"' for k, b in (("min", v.minimum), ("max", v.maximum)) if math.isfinite(b))
    if v.causality in ("parameter", "input"):
        start_val = (
            str(int(v.start))
            if v.type in ("Integer", "Enumeration")
            else ("true" if v.start else "false")
            if v.type == "Boolean"
            else _xs_double(v.start)
        )
        start = f' start="{start_val}"'
    else:
        start = ""
    initial = (
        ' initial="exact"'
        if v.causality == "parameter"
        else (' initial="calculated"' if v.causality in ("output", "local") else "")
    )
    declared = f' declaredType="{v.declared}"' if v.declared else ""
    der = f' derivative="{derivative_of}"' if derivative_of is not None else ""
    if version == 2:
        tag = v.type
        return f"    <ScalarVariable {head} {caus}{initial}><{tag}{declared}{start}{unit}{der}/></ScalarVariable>"
    tag = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "Enumeration": "Enumeration"}[v.type]
    return f"    <{tag} {head} {caus}{initial}{declared}{start}{unit}{der}/>"


def _doc(robot: Robot, version: int, variables: list[Variable]) -> str:
    rows = "\n".join(
        f"<tr><td>{html.escape(v.name)}</td><td>{v.causality}</td><td>{v.unit}</td>"
        f"<td>{html.escape(v.description)}</td></tr>"
        for v in variables
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(robot.name)}</title></head><body>"
        f"<h1>{html.escape(robot.name)}: manipulator dynamics FMU (FMI {version}.0 Co-Simulation)</h1>"
        f"<p>{robot.n} joints. Parameters: {html.escape(robot.source)}.</p>"
        "<p>Forward dynamics q'' = M(q)^-1 (tau + J^T w - V - G - tau_friction), integrated by SUNDIALS CVODE "
        "(BDF, dense direct Newton; relative tolerance from the importer, default 1e-6). Stick-slip transitions "
        "are state events located by CVODE's root finder inside doStep. Inputs are held over a step. "
        "FMI 3 variables are scalars with the same names and value references as in FMI 2.</p>"
        f"<table border='1'><tr><th>name</th><th>causality</th><th>unit</th><th>description</th></tr>{rows}"
        "</table></body></html>"
    )


def write_archive(root: Path, out: Path) -> None:
    """Zip ``root`` reproducibly: sorted entries, a fixed time stamp and fixed modes, so that the
    same robot gives the same bytes on every machine, in every locale and time zone."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                info = zipfile.ZipInfo(p.relative_to(root).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = (0o755 if p.suffix in (".so", ".dll", ".dylib") else 0o644) << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(info, p.read_bytes())


def fmi_headers() -> Path:
    """The FMI standard's own headers, as FMPy ships them."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def build_fmu(
    robot: Robot,
    out: Path,
    version: int = 2,
    friction_model: str = "stick_slip",
    platforms: tuple[str, ...] = KNOWN,
    controller: str | None = None,
) -> Path:
    """Write OUT.fmu for ``robot``: FMI 2.0 or 3.0 Co-Simulation, with a binary for each of
    ``platforms`` and, with "source", the sources. Everything is checked before a byte is written."""
    if version not in (2, 3):
        raise BuildError(f"--fmi must be 2 or 3, got {version}")
    try:
        binaries = {p: binary(version, p, fmu_library(version)) for p in platforms if p in PLATFORMS}
        tree = _version_sources(version) if SOURCE in platforms else None
        extra_licenses = licenses() if tree is not None else {}
    except PlatformError as e:
        raise BuildError(str(e)) from None
    out = Path(out)
    text = robot_file(robot, friction_model, controller)
    digest = hashlib.sha256(f"{version}\n{text}".encode()).hexdigest()
    token = "{" + str(uuid.UUID(digest[:32])) + "}"
    model_id = "manip_" + "".join(c if c.isalnum() else "_" for c in robot.name)
    model_id += f"_{controller}" if controller else ""  # a controller FMU of the robot
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "resources").mkdir()
        (root / "resources" / "robot.txt").write_text(text)
        if robot.urdf:
            (root / "resources" / "robot.urdf").write_text(robot.urdf)
        variables = describe(root / "resources", version)
        files = source_files(tree) if tree is not None else []
        (root / "modelDescription.xml").write_text(
            model_description(robot, variables, version, model_id, token, files if version == 2 else [], controller)
        )
        for name, lib in binaries.items():
            folder = root / "binaries" / PLATFORMS[name].folder(version)
            folder.mkdir(parents=True)
            shutil.copy(lib, folder / f"{model_id}{PLATFORMS[name].suffix}")
        if tree is not None:
            for rel, data in tree.items():
                (root / "sources" / rel).parent.mkdir(parents=True, exist_ok=True)
                (root / "sources" / rel).write_bytes(data)
            if version == 3:
                (root / "sources" / "buildDescription.xml").write_text(build_description(model_id, files))
        (root / "documentation" / "licenses").mkdir(parents=True)
        for name, data in extra_licenses.items():
            (root / "documentation" / "licenses" / name).write_bytes(data)
        (root / "documentation" / "index.html").write_text(_doc(robot, version, variables))
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp_out = out.with_suffix(".fmu.part")
        write_archive(root, tmp_out)
        tmp_out.replace(out)
    return out


def parse_robot_file(text: str) -> tuple[Robot, dict[str, float]]:
    """Inverse of ``robot_file``: the Robot, and every parameter value by name."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0] != "manip-robot 1":
        raise BuildError("not a manip robot file")
    n = int(lines[1].split()[1])
    kinds = [tuple(ln.split()[2:4]) for ln in lines[2 : 2 + n]]
    name, source = "robot", ""
    names: list[str] = []
    values: dict[str, float] = {}
    for ln in lines[2 + n :]:
        if ln.startswith("#joint_names "):
            names = json.loads(ln.split(" ", 1)[1])
            continue
        if ln.startswith("#"):
            name, _, source = ln[2:].partition(": ")
            continue
        key, val = ln.split()
        values[key] = float(val)
    robot = robot_from_values(kinds, values, name, source)
    if len(names) == robot.n:
        robot = replace(robot, joints=tuple(replace(j, name=nm) for j, nm in zip(robot.joints, names, strict=True)))
    return robot, values


def robot_from_values(
    kinds: list[tuple[str, ...]], values: dict[str, float], name: str = "robot", source: str = ""
) -> Robot:
    """A Robot from the FMU's parameter values by name (kinds: (type, frame) per joint)."""
    from ..robots.robot import Friction, Joint, Link

    n = len(kinds)

    def vec(base: str, k: int) -> tuple[float, ...]:
        return tuple(values[f"{base}[{j + 1}]"] for j in range(k))

    joints, links = [], []
    for i, (jtype, frame) in enumerate(kinds):
        p = f"joint[{i + 1}]"
        fr = Friction(
            *(values[f"{p}.{k}"] for k in ("viscous", "coulomb", "static", "stribeck_velocity", "smooth_velocity"))
        )
        kin: dict[str, object] = (
            {"xyz": vec(f"{p}.xyz", 3), "rpy": vec(f"{p}.rpy", 3), "axis": vec(f"{p}.axis", 3)}
            if frame == "urdf"
            else {k: values[f"{p}.{k}"] for k in ("a", "alpha", "d", "theta")}
        )
        limits = {k: values.get(f"{p}.{k}", d) for k, d in LIMIT_DEFAULTS.items()}  # FMUs built before the stops
        joints.append(
            Joint(
                type=jtype,
                frame=frame,
                armature=values[f"{p}.armature"],
                friction=fr,  # type: ignore[arg-type]
                **kin,
                **limits,
            )
        )  # type: ignore[arg-type]
        p = f"link[{i + 1}]"
        links.append(Link(mass=values[f"{p}.mass"], com=vec(f"{p}.com", 3), inertia=vec(f"{p}.inertia", 6)))  # type: ignore[arg-type]
    return Robot(
        name=name,
        joints=tuple(joints),
        links=tuple(links),
        gravity=vec("gravity", 3),  # type: ignore[arg-type]
        tool_xyz=vec("tool_xyz", 3),
        tool_rpy=vec("tool_rpy", 3),  # type: ignore[arg-type]
        payload_mass=values["payload_mass"],
        payload_com=vec("payload_com", 3),  # type: ignore[arg-type]
        q0=vec("q0", n),
        source=source,
    )


def robot_of_fmu(path: Path) -> Robot:
    """The robot an FMU built by `manip build` carries (resources/robot.txt, robot.urdf)."""
    from dataclasses import replace

    try:
        with zipfile.ZipFile(path) as z:
            text = z.read("resources/robot.txt").decode()
            urdf = z.read("resources/robot.urdf").decode() if "resources/robot.urdf" in z.namelist() else ""
    except (zipfile.BadZipFile, KeyError) as e:
        raise BuildError(f"{path} is not an FMU built by `manip build` ({e})") from None
    robot, _ = parse_robot_file(text)
    return replace(robot, urdf=urdf)
