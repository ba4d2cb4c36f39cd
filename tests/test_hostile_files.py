"""Hostile robot files: URDFs, DH tables and an FMU's resources/robot.txt, mutated at random from real
ones and written by hand to attack the parsers (entity bombs, external entities, cycles, deep trees,
huge files). Each is read, or refused with one line that says what is wrong: never a traceback of
another kind, a hang, a crash (the robot.txt cases run over the ASan build in `make test-asan`) or a
huge allocation. An accepted file is a robot the core accepts too."""

from __future__ import annotations

import copy
import math
import random
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
import yaml

from harness.core import CoreError, Dynamics
from harness.robots.dh_table import DHTableError, load_dh_table
from harness.robots.presets import rr
from harness.robots.urdf import URDFError, load_urdf
from tests.conftest import PANDA_LOCK, panda_urdf, ur5_urdf
from tests.fmi_fuzz import Fuzzer, Sequence

BAD_NUMBERS = ("nan", "inf", "-inf", "-1", "1e308", "-1e308", "abc", "", "1 2", "0x10", "1e999", "5e-324")


def outcome(load) -> str:  # type: ignore[no-untyped-def]
    """'read' (and the core accepts the robot), or 'refused: <one line>'. Any other exception fails."""
    try:
        robot = load()
        Dynamics(robot)
    except (URDFError, DHTableError, CoreError, ValueError) as e:
        msg = str(e)
        assert msg and "\n" not in msg and len(msg) < 400, msg
        assert "Traceback" not in msg
        return f"refused: {msg}"
    return "read"


# ---- URDF -------------------------------------------------------------------------------------------


def mutate_urdf(root: ET.Element, rng: random.Random) -> ET.Element:
    root = copy.deepcopy(root)
    elements = [el for el in root.iter() if el is not root]
    parent_of = {c: p for p in root.iter() for c in p}
    numeric = [e for e in elements if e.tag in ("origin", "mass", "inertia", "axis", "limit", "dynamics")]
    el = rng.choice(numeric if numeric and rng.random() < 0.5 else elements)
    kind = rng.randrange(8)
    if kind == 0:  # an element removed
        parent_of[el].remove(el)
    elif kind == 1 and el.attrib:  # an attribute removed
        del el.attrib[rng.choice(sorted(el.attrib))]
    elif kind == 2:  # an element duplicated
        parent_of[el].append(copy.deepcopy(el))
    elif kind in (3, 4) and el.attrib:  # a number made hostile
        key = rng.choice(sorted(el.attrib))
        el.set(key, rng.choice(BAD_NUMBERS) if key != "xyz" else rng.choice(("nan 0 0", "0 0", "1e308 0 0", "a b c")))
    elif kind == 5:  # a joint's type made unknown, or floating
        joints = root.findall("joint")
        if joints:
            rng.choice(joints).set("type", rng.choice(("spherical", "floating", "planar", "", "REVOLUTE")))
    elif kind == 6:  # a cycle: a joint's child rewired to the root, or to its own parent
        joints = root.findall("joint")
        if joints:
            j = rng.choice(joints)
            child, parent = j.find("child"), j.find("parent")
            if child is not None and parent is not None:
                child.set(
                    "link", rng.choice((root.findall("link")[0].get("name", ""), parent.get("link", ""), "nowhere"))
                )
    else:  # a second root
        ET.SubElement(root, "link", name=f"orphan{rng.randrange(100)}")
    return root


def real_urdfs() -> dict[str, tuple[str, dict[str, float]]]:
    out = {"six-link chain": (chain_urdf(6), {})}
    try:
        out["panda"] = (panda_urdf().read_text(), PANDA_LOCK)
        out["ur5"] = (ur5_urdf().read_text(), {})
    except BaseException:  # example-robot-data missing: the exported robot alone
        pass
    return out


def test_mutated_urdfs_are_read_or_refused_with_one_line():
    rng = random.Random(15)
    results: dict[str, int] = {}
    total = 0
    for _name, (text, lock) in real_urdfs().items():
        root = ET.fromstring(text)
        for _ in range(150):
            mutated = ET.tostring(mutate_urdf(root, rng), encoding="unicode")
            # a lock of a joint the mutation removed is the user's error, reported as such
            res = outcome(lambda m=mutated, lk=lock: load_urdf(m, lock=lk))
            key = res if res == "read" else "refused"
            results[key] = results.get(key, 0) + 1
            total += 1
    assert total >= 450 and results.get("refused", 0) > 100 and results.get("read", 0) > 50, results


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE robot [
 <!ENTITY a "aaaaaaaaaa">
 <!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">
 <!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">
 <!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">
 <!ENTITY e "&d;&d;&d;&d;&d;&d;&d;&d;&d;&d;">
 <!ENTITY f "&e;&e;&e;&e;&e;&e;&e;&e;&e;&e;">
 <!ENTITY g "&f;&f;&f;&f;&f;&f;&f;&f;&f;&f;">
 <!ENTITY h "&g;&g;&g;&g;&g;&g;&g;&g;&g;&g;">
]>
<robot name="&h;"><link name="base"/></robot>"""

EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="x"><link name="&secret;"/></robot>"""


def chain_urdf(n: int, fixed: bool = False) -> str:
    parts = ['<robot name="long">', '<link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>'
        )
        parts.append(
            f'<joint name="j{i}" type="{"fixed" if fixed else "revolute"}"><parent link="l{i - 1}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>'
        )
    return "".join(parts) + "</robot>"


@pytest.mark.parametrize(
    ("case", "text", "pattern"),
    [
        ("entity bomb", BILLION_LAUGHS, "DTDs, entities and external references are not read"),
        ("external entity", EXTERNAL, "DTDs, entities and external references are not read"),
        ("not a robot", "<html><body/></html>", "root element is <html>"),
        ("deep nesting", "<robot>" + "<a>" * 20000 + "</a>" * 20000 + "</robot>", "no moving joint|one root|not valid"),
        ("a tree 2,000 links deep", chain_urdf(2000, fixed=True), "2000 links deep"),
        ("300 moving joints", chain_urdf(300), "300 joints: the model takes 1 to 256"),
        (
            "unknown link",
            '<robot><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
            '<child link="b"/></joint></robot>',
            "names link 'b', which is not defined",
        ),
        (
            "two parents",
            '<robot><link name="a"/><link name="b"/><link name="c"/>'
            '<joint name="j1" type="revolute"><parent link="a"/><child link="c"/></joint>'
            '<joint name="j2" type="revolute"><parent link="b"/><child link="c"/></joint></robot>',
            "child of two joints",
        ),
        (
            "a cycle off the root",
            '<robot><link name="r"/><link name="a"/><link name="b"/>'
            '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>'
            '<joint name="j2" type="revolute"><parent link="b"/><child link="a"/></joint></robot>',
            "not connected",
        ),
        ("duplicate link", '<robot><link name="a"/><link name="a"/></robot>', "defined twice"),
        ("negative mass", chain_urdf(2).replace('<mass value="1"/>', '<mass value="-3"/>', 1), "is negative"),
        ("NaN inertia", chain_urdf(2).replace('ixx="0.1"', 'ixx="nan"', 1), "'nan' is not a finite number"),
        ("huge number", chain_urdf(2).replace('xyz="0 0 0.1"', 'xyz="0 0 1e999"', 1), "not a finite number"),
    ],
)
def test_hand_written_hostile_urdfs_are_refused_naming_the_problem(case, text, pattern):
    res = outcome(lambda: load_urdf(text))
    assert res.startswith("refused") and __import__("re").search(pattern, res), (case, res)


def test_a_huge_urdf_file_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "big.urdf"
    with big.open("wb") as f:  # sparse: 65 MB on paper, nothing on disk
        f.truncate(65 << 20)
    assert "larger than 64 MB is refused" in outcome(lambda: load_urdf(big))


# ---- DH tables ------------------------------------------------------------------------------------

VALID_TABLE = {
    "name": "arm",
    "convention": "mdh",
    "gravity": [0, 0, -9.81],
    "tool": {"xyz": [0, 0, 0.1], "rpy": [0, 0, 0]},
    "joint": [
        {
            "type": "revolute",
            "a": 0.0,
            "alpha": 0.0,
            "d": 0.1,
            "theta": 0.0,
            "mass": 2.0,
            "com": [0.1, 0, 0],
            "inertia": [0.01, 0.01, 0.01, 0, 0, 0],
            "friction": {"viscous": 0.1, "coulomb": 0.2, "static": 0.3},
        },
        {
            "type": "prismatic",
            "a": 0.3,
            "alpha": 1.5707963267948966,
            "d": 0.0,
            "theta": 0.0,
            "mass": 1.0,
            "com": [0, 0, 0.05],
            "inertia": [0.01, 0.01, 0.005, 0, 0, 0],
        },
    ],
}
HOSTILE_VALUES = ("x", None, [], {}, math.nan, math.inf, -1, 1e308, True, [1, 2], {"a": 1}, "1.0", -0.0)


def mutate_table(rng: random.Random) -> object:
    data = copy.deepcopy(VALID_TABLE)
    kind = rng.randrange(6)
    if kind == 0:  # a top-level value replaced
        data[rng.choice(sorted(data))] = rng.choice(HOSTILE_VALUES)
    elif kind in (1, 2):  # a joint field replaced
        row = rng.choice(data["joint"])
        row[rng.choice(sorted(row))] = rng.choice(HOSTILE_VALUES)
    elif kind == 3:  # a key removed or an unknown key added
        row = rng.choice(data["joint"])
        if rng.random() < 0.5:
            del row[rng.choice(sorted(row))]
        else:
            row["mystery"] = 1
    elif kind == 4:  # a row that is not a table
        data["joint"][rng.randrange(2)] = rng.choice(HOSTILE_VALUES)
    else:  # not a table at all
        return rng.choice((["joint"], "joint", 3, None))
    return data


def test_mutated_dh_tables_are_read_or_refused_with_one_line(tmp_path):
    rng = random.Random(16)
    seen = {"read": 0, "refused": 0}
    for k in range(300):
        path = tmp_path / f"t{k}.yaml"
        path.write_text(yaml.safe_dump(mutate_table(rng)))
        res = outcome(lambda p=path: load_dh_table(p))
        seen["read" if res == "read" else "refused"] += 1
    # and TOML: the valid table's text with bytes flipped or cut
    toml = tmp_path / "arm.toml"
    text = "\n".join(
        [
            'name = "arm"',
            'convention = "dh"',
            "gravity = [0, 0, -9.81]",
            "",
            "[[joint]]",
            'type = "revolute"',
            "a = 0.3",
            "d = 0.1",
            "mass = 2.0",
            "com = [0.1, 0, 0]",
            "inertia = [0.01, 0.01, 0.01, 0, 0, 0]",
            "friction = { viscous = 0.1, coulomb = 0.2, static = 0.3 }",
        ]
    )
    toml.write_text(text)
    assert outcome(lambda: load_dh_table(toml)) == "read"
    for k in range(200):
        b = bytearray(text.encode())
        if k % 2:
            for _ in range(rng.randint(1, 3)):
                b[rng.randrange(len(b))] = rng.randrange(256)
        else:
            b = b[: rng.randrange(len(b))]
        path = tmp_path / f"m{k}.toml"
        path.write_bytes(bytes(b))
        res = outcome(lambda p=path: load_dh_table(p))
        seen["read" if res == "read" else "refused"] += 1
    assert seen["refused"] > 250 and seen["read"] > 20, seen


def test_a_yaml_alias_bomb_and_a_huge_table_are_refused(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]" for i in range(1, 12)]
    lines.append("joint: *a11")
    bomb.write_text("\n".join(lines))
    assert outcome(lambda: load_dh_table(bomb)).startswith("refused")
    huge = tmp_path / "huge.yaml"
    with huge.open("wb") as f:
        f.truncate(2 << 20)
    assert "larger than 1 MB is refused" in outcome(lambda: load_dh_table(huge))


# ---- resources/robot.txt inside an FMU ---------------------------------------------------------------


def mutate_robot_txt(lines: list[str], rng: random.Random) -> str:
    out = list(lines)
    k = rng.randrange(len(out))
    kind = rng.randrange(9)
    if kind == 0:
        del out[k]
    elif kind == 1:
        out.insert(k, out[k])
    elif kind in (2, 3) and " " in out[k]:
        key = out[k].split(" ")[0]
        out[k] = f"{key} {rng.choice((*BAD_NUMBERS, '2147483648', '1e300', '3'))}"
    elif kind == 4:
        out[1] = f"n {rng.choice(('0', '-1', '257', '100000', '3', 'abc', '1'))}"
    elif kind == 5:
        out[2] = rng.choice(("joint 1 spherical mdh", "joint 1 revolute xyz", "joint 2 revolute mdh", "joint"))
    elif kind == 6:
        out[k] = "x" * rng.choice((600, 10000))
    elif kind == 7:
        out.append("no_such_parameter 1.0")
    else:
        return "\n".join(out)[: rng.randrange(len("\n".join(out)))]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("version", [2, 3])
def test_an_edited_robot_txt_is_refused_at_instantiation_or_initialization(fmus, version, tmp_path):
    fz = Fuzzer(fmus.get(rr(), version), seed=17 + version, workdir=tmp_path)
    txt = tmp_path / "resources" / "robot.txt"
    lines = txt.read_text().splitlines()
    rng = random.Random(18)
    refused = initialized = 0
    for k in range(250):
        txt.write_bytes(
            bytes(rng.randrange(256) for _ in range(64)) if k % 50 == 7 else mutate_robot_txt(lines, rng).encode()
        )
        before = len(fz.messages)
        inst = fz.instantiate()
        if inst is None:
            assert len(fz.messages) > before, "instantiation failed without a message"
            assert "robot.txt" in " ".join(fz.messages[before:]) or "robot" in fz.messages[-1]
            refused += 1
            continue
        seq = Sequence(fz, inst)
        seq.enter_init()
        seq.exit_init()  # a parameter the model refuses: Error here, with a message
        for _ in range(3):
            seq.do_step()
        initialized += seq.state in "SD"
        fz.free(inst)
    assert fz.report.violations == [], fz.report.violations[:5]
    assert refused > 100 and initialized > 20, (refused, initialized)
    with zipfile.ZipFile(fmus.get(rr(), version)) as z:  # the FMU itself was not touched
        assert z.read("resources/robot.txt").decode().splitlines() == lines
    assert Path(txt).exists()
