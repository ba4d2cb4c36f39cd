"""`manip ssp`: an arm and its controller as an SSP 1.0 package (the Modelica Association's System Structure
and Parameterization standard), for SSP tools and co-simulation engines (libcosim, FMPy's SSP support).

SYSTEM.ssp is a zip archive:
  SystemStructure.ssd          the system: two components, their connectors, the connections by
                               variable name, the default experiment (start and stop time)
  resources/arm.fmu            the arm (`manip build ROBOT`, FMI 2.0: what libcosim loads)
  resources/controller.fmu     its controller (`manip build ROBOT --controller LAW`)
  resources/arm.ssv            each component's parameter values (SSP parameter sets), bound to it
  resources/controller.ssv

Connections: controller.tau[i] -> arm.tau[i]; arm.q[i] -> controller.q[i]; arm.qd[i] -> controller.qd[i].
The controller follows its internal reference (ref_internal): q_ref = q0 + A (1 - cos 2 pi f t), the
harness's `--input ct` trajectory, so that the system needs no third FMU.
"""

from __future__ import annotations

import math
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from .fmu.build import CONTROLLERS, BuildError, build_fmu
from .robots.robot import Robot

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
ARM, CONTROLLER = "arm", "controller"


class SSPError(ValueError):
    pass


@dataclass
class System:
    """What `manip ssp` packages: the robot, the controller's law and gains, the reference, the experiment."""

    robot: Robot
    law: str = "ct"
    kp: float = 400.0
    kd: float | None = None  # default 2 sqrt(kp): critically damped
    amplitude: float = 0.3
    frequency: float = 0.25
    stop_time: float = 2.0
    arm_values: dict[str, float] = field(default_factory=dict)  # --set arm.NAME=V
    controller_values: dict[str, float] = field(default_factory=dict)  # --set controller.NAME=V

    def controller_parameters(self) -> dict[str, float | bool]:
        n, q0 = self.robot.n, self.robot.start_q
        kd = self.kd if self.kd is not None else 2.0 * math.sqrt(self.kp)
        out: dict[str, float | bool] = {"ref_internal": True, "ref_frequency": self.frequency}
        for i in range(n):
            out |= {f"kp[{i + 1}]": self.kp, f"kd[{i + 1}]": kd, f"ref_q0[{i + 1}]": q0[i],
                    f"ref_amplitude[{i + 1}]": self.amplitude}  # fmt: skip
        return out | self.controller_values


def _connectors(names: list[tuple[str, str]]) -> list[str]:
    return [f'          <ssd:Connector name={quoteattr(nm)} kind="{kind}"><ssc:Real/></ssd:Connector>'
            for nm, kind in names]  # fmt: skip


def system_description(name: str, n: int, stop_time: float) -> str:
    joints = range(1, n + 1)
    arm = [(f"tau[{i}]", "input") for i in joints] + [(f"{b}[{i}]", "output") for b in ("q", "qd") for i in joints]
    ctrl = [(f"{b}[{i}]", "input") for b in ("q", "qd") for i in joints] + [(f"tau[{i}]", "output") for i in joints]
    links = [(CONTROLLER, f"tau[{i}]", ARM, f"tau[{i}]") for i in joints]
    links += [(ARM, f"{b}[{i}]", CONTROLLER, f"{b}[{i}]") for b in ("q", "qd") for i in joints]
    L = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription xmlns:ssd="{NS["ssd"]}" xmlns:ssc="{NS["ssc"]}" xmlns:ssv="{NS["ssv"]}" '
        f'version="1.0" name={quoteattr(name)}>',
        f"  <ssd:System name={quoteattr(name)}>",
        "    <ssd:Elements>",
    ]
    for comp, conns in ((ARM, arm), (CONTROLLER, ctrl)):
        L.append(f'      <ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" '
                 f'source="resources/{comp}.fmu">')  # fmt: skip
        L.append("        <ssd:Connectors>")
        L += _connectors(conns)
        L.append("        </ssd:Connectors>")
        L.append("        <ssd:ParameterBindings>")
        L.append('          <ssd:ParameterBinding type="application/x-ssp-parameter-set" '
                 f'source="resources/{comp}.ssv"/>')
        L.append("        </ssd:ParameterBindings>")
        L.append("      </ssd:Component>")
    L.append("    </ssd:Elements>")
    L.append("    <ssd:Connections>")
    L += [f'      <ssd:Connection startElement="{a}" startConnector={quoteattr(ac)} endElement="{b}" '
          f"endConnector={quoteattr(bc)}/>" for a, ac, b, bc in links]  # fmt: skip
    L.append("    </ssd:Connections>")
    L.append("  </ssd:System>")
    L.append(f'  <ssd:DefaultExperiment startTime="0" stopTime="{stop_time!r}"/>')
    L.append("</ssd:SystemStructureDescription>")
    return "\n".join(L) + "\n"


def parameter_set(name: str, values: dict[str, float | bool]) -> str:
    """An SSP parameter set (.ssv): Booleans as ssv:Boolean, numbers as ssv:Real."""
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<ssv:ParameterSet xmlns:ssv="{NS["ssv"]}" xmlns:ssc="{NS["ssc"]}" version="1.0" name={quoteattr(name)}>',
         "  <ssv:Parameters>"]  # fmt: skip
    for key, v in values.items():
        if isinstance(v, bool):
            typed = f'<ssv:Boolean value="{"true" if v else "false"}"/>'
        else:
            if not math.isfinite(float(v)):
                raise SSPError(f"{name}.{key} = {v}: an SSP parameter value must be finite")
            typed = f'<ssv:Real value="{float(v)!r}"/>'
        L.append(f"    <ssv:Parameter name={quoteattr(key)}>{typed}</ssv:Parameter>")
    L += ["  </ssv:Parameters>", "</ssv:ParameterSet>"]
    return "\n".join(L) + "\n"


def write_ssp(system: System, out: str | Path, platforms: tuple[str, ...] = ("x86_64-linux",)) -> Path:
    """Write SYSTEM.ssp (see the module's docstring); everything is checked before the archive is written."""
    if system.law not in CONTROLLERS:
        raise SSPError(f"--controller must be one of {', '.join(CONTROLLERS)}, got {system.law!r}")
    if not (system.stop_time > 0.0 and math.isfinite(system.stop_time)):
        raise SSPError(f"--stop-time must be a finite time > 0, got {system.stop_time}")
    out = Path(out)
    robot = system.robot
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        try:
            arm = build_fmu(robot, root / "arm.fmu", 2, platforms=platforms)
            ctrl = build_fmu(robot, root / "controller.fmu", 2, platforms=platforms, controller=system.law)
        except BuildError as e:
            raise SSPError(str(e)) from None
        files = {
            "SystemStructure.ssd": system_description(f"{robot.name}_{system.law}", robot.n, system.stop_time),
            "resources/arm.ssv": parameter_set(ARM, dict(system.arm_values)),
            "resources/controller.ssv": parameter_set(CONTROLLER, system.controller_parameters()),
        }
        tmp_out = out.with_name(out.name + ".part")
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as z:
            for name, text in files.items():
                z.writestr(zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0)), text)
            for name, path in (("resources/arm.fmu", arm), ("resources/controller.fmu", ctrl)):
                z.writestr(zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0)), path.read_bytes())
        try:
            read_system(tmp_out)  # what a reader checks, before the archive takes its name
        except SSPError:
            tmp_out.unlink()
            raise
        tmp_out.replace(out)
    return out


@dataclass(frozen=True)
class Connection:
    start: tuple[str, str]  # (component, variable)
    end: tuple[str, str]


@dataclass
class Package:
    """An SSP archive opened into a directory: each component's FMU there, its parameter values (from its
    parameter bindings), the checked connections and the default experiment."""

    sources: dict[str, str]  # component -> archive path of its FMU
    fmus: dict[str, Path]  # component -> the FMU, extracted
    values: dict[str, dict[str, float | int | bool | str]]  # component -> parameter name -> value
    connections: list[Connection]
    start_time: float = 0.0
    stop_time: float | None = None


def read_system(path: str | Path) -> tuple[dict[str, str], list[Connection]]:
    """An SSP's components ({name: archive path of its FMU}) and connections, checked as ``open_system``."""
    with tempfile.TemporaryDirectory() as tmp:
        pkg = open_system(path, Path(tmp))
    return pkg.sources, pkg.connections


_SSV_TYPES = {"Real": float, "Integer": int, "Boolean": lambda v: v.strip() in ("true", "1"), "String": str,
              "Enumeration": str}  # fmt: skip


def _parameter_set(root: Any, where: str) -> dict[str, float | int | bool | str]:
    """The values of an ssv:ParameterSet element (ssv:Real, Integer, Boolean, String, Enumeration)."""
    ssv = f"{{{NS['ssv']}}}"
    out: dict[str, float | int | bool | str] = {}
    for p in root.iter(f"{ssv}Parameter"):
        name = p.get("name", "")
        typed = next(iter(p), None)
        kind = typed.tag.removeprefix(ssv) if typed is not None else ""
        if kind not in _SSV_TYPES or typed is None or typed.get("value") is None:
            raise SSPError(f"{where}: parameter {name!r} has no ssv:Real, Integer, Boolean, String or Enumeration")
        try:
            out[name] = _SSV_TYPES[kind](typed.get("value"))
        except ValueError:
            raise SSPError(f"{where}: parameter {name!r}: {typed.get('value')!r} is not an ssv:{kind}") from None
    return out


def open_system(path: str | Path, into: Path) -> Package:
    """Open an SSP into the directory ``into``, checked: the archive and its SystemStructure.ssd read, every
    component's FMU and parameter set is in the archive, every parameter names a variable of its component,
    and every connection joins an output of its start component to an input of its end component by
    variable names those FMUs have."""
    from defusedxml import ElementTree as SafeET
    from fmpy import read_model_description

    path = Path(path)
    try:
        z = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        raise SSPError(f"{path}: not an SSP archive ({e})") from None

    def xml(member: str) -> Any:
        try:
            return SafeET.fromstring(z.read(member))
        except SafeET.ParseError as e:
            raise SSPError(f"{path}: {member}: {e}") from None

    with z:
        names = set(z.namelist())
        if "SystemStructure.ssd" not in names:
            raise SSPError(f"{path}: no SystemStructure.ssd")
        root = xml("SystemStructure.ssd")
        ssd = f"{{{NS['ssd']}}}"
        system = root.find(f"{ssd}System")
        if system is None:
            raise SSPError(f"{path}: SystemStructure.ssd has no ssd:System")
        pkg = Package({}, {}, {}, [])
        variables: dict[str, dict[str, str]] = {}
        for comp in system.iter(f"{ssd}Component"):
            name, source = comp.get("name", ""), comp.get("source", "")
            if source not in names:
                raise SSPError(f"{path}: component {name!r}: its FMU {source!r} is missing from the archive")
            fmu = into / str(len(pkg.fmus)) / Path(source).name  # a folder per component: names may repeat
            fmu.parent.mkdir()
            fmu.write_bytes(z.read(source))
            try:
                md = read_model_description(str(fmu))
            except Exception as e:  # FMPy raises bare Exceptions
                raise SSPError(f"{path}: component {name!r}: {source} is not an FMU ({e})") from None
            pkg.sources[name], pkg.fmus[name] = source, fmu
            variables[name] = {v.name: v.causality for v in md.modelVariables}
            values: dict[str, float | int | bool | str] = {}
            for b in comp.iter(f"{ssd}ParameterBinding"):
                where = f"component {name!r}: parameter binding"
                if b.get("prefix"):
                    raise SSPError(f"{path}: {where}: prefix={b.get('prefix')!r} is not supported")
                src = b.get("source")
                if src is None:  # inline: ssd:ParameterValues/ssv:ParameterSet
                    values |= _parameter_set(b, f"{path}: {where}")
                elif src not in names:
                    raise SSPError(f"{path}: {where}: {src!r} is missing from the archive")
                else:
                    values |= _parameter_set(xml(src), f"{path}: {src}")
            unknown = [k for k in values if k not in variables[name]]
            if unknown:
                raise SSPError(f"{path}: component {name!r} has no variable {unknown[0]!r} (in its parameter values)")
            pkg.values[name] = values
        for c in system.iter(f"{ssd}Connection"):
            a, ac, b, bc = (c.get(k, "") for k in ("startElement", "startConnector", "endElement", "endConnector"))
            what = f"connection {a}.{ac} -> {b}.{bc}"
            for comp_name, var, want in ((a, ac, "output"), (b, bc, "input")):
                if comp_name not in variables:
                    raise SSPError(f"{path}: {what}: no component {comp_name!r}")
                if var not in variables[comp_name]:
                    raise SSPError(f"{path}: {what}: {comp_name} has no variable {var!r}")
                if variables[comp_name][var] != want:
                    raise SSPError(
                        f"{path}: {what}: {comp_name}.{var} is an {variables[comp_name][var]}, not an {want}"
                    )
            if any(other.end == (b, bc) for other in pkg.connections):
                raise SSPError(f"{path}: {what}: {b}.{bc} is connected twice (an input takes one connection)")
            pkg.connections.append(Connection((a, ac), (b, bc)))
        de = root.find(f"{ssd}DefaultExperiment")
        if de is not None:
            try:
                pkg.start_time = float(de.get("startTime", "0"))
                pkg.stop_time = float(de.get("stopTime")) if de.get("stopTime") is not None else None
            except ValueError:
                raise SSPError(f"{path}: ssd:DefaultExperiment: its times are not numbers") from None
    return pkg
