"""Reading logs by channel and time window (harness.log.read): the same numbers as a
message-by-message decode with the mcap library's own reader and protobuf, in memory that
follows what was asked for."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader

import harness
from harness.log.load import PROTO, Run, iter_blocks, load, message_columns
from harness.simulate import simulate

PER_STEP = ("/joint_states", "/joint_friction", "/input/tau", "/energy")


@pytest.fixture(scope="module")
def panda_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """5 s of the Panda under sine torques with stick-slip friction: many chunks, friction events."""
    out = tmp_path_factory.mktemp("logs") / "panda.mcap"
    simulate("panda", 5.0, 1e-3, "sine:3:0.5", out, quiet=True)
    return out


def reference(path: Path) -> tuple[dict[str, pd.DataFrame], list[tuple[float, str]]]:
    """Every message through the mcap library's reader and protobuf's parser, one at a time."""
    rows: dict[str, list[tuple[float, dict]]] = {}
    events = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            t = message.log_time * 1e-9
            if channel.message_encoding != "protobuf":
                continue
            m = PROTO[schema.name].FromString(message.data)
            if schema.name == "foxglove.Log":
                events.append((t, m.message))
                continue
            rows.setdefault(channel.topic, []).append((t, message_columns(m)))
    frames = {
        topic: pd.DataFrame([r for _, r in recs], index=pd.Index([t for t, _ in recs], name="t"))
        for topic, recs in rows.items()
    }
    return frames, events


def assert_same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    assert list(a.columns) == list(b.columns)
    np.testing.assert_array_equal(a.index.to_numpy(), b.index.to_numpy())
    for c in a.columns:
        np.testing.assert_array_equal(a[c].to_numpy(), b[c].to_numpy(), err_msg=c)


def test_harness_load_is_importable_from_the_package():
    assert harness.load is load and harness.iter_blocks is iter_blocks


def test_vectorized_load_equals_a_message_by_message_decode(panda_log):
    run = load(panda_log)
    frames, events = reference(panda_log)
    assert set(run.frames) == set(frames) and len(frames) >= 6
    for topic, df in frames.items():
        assert_same(run.frames[topic], df)
        assert run.channels[topic] == len(df)
    assert run.events == events and len(events) > 0
    assert run.frames["/joint_states"].shape == (5001, 28)


def test_a_channel_and_a_window_equal_the_full_loads_slices_bitwise(panda_log):
    full = load(panda_log)
    for topic in (*PER_STEP, "/tf", "/tool_pose"):
        one = load(panda_log, channels=[topic])
        assert list(one.frames) == [topic]
        assert_same(one.frames[topic], full.frames[topic])
    for start, end in ((1.2345, 2.5), (0.0, 0.0), (4.9995, None), (None, 0.01), (3.0, 3.0)):
        win = load(panda_log, channels=["/joint_states", "/tf", "/friction_events"], start=start, end=end)
        for topic in ("/joint_states", "/tf"):
            assert_same(win.frames[topic], full.frames[topic].loc[start:end])
        lo, hi = start if start is not None else -np.inf, end if end is not None else np.inf
        assert win.events == [e for e in full.events if lo <= e[0] <= hi]
    assert load(panda_log, channels=["/joint_states"], start=3.0, end=3.0).channels["/joint_states"] == 1


def test_an_unknown_channel_is_a_clear_error(panda_log):
    with pytest.raises(harness.LogError, match="no channel /nope"):
        load(panda_log, channels=["/nope"])


def test_blocks_concatenate_to_the_full_load(panda_log):
    full = load(panda_log)
    parts: dict[str, list] = {}
    sizes = []
    for blk in iter_blocks(panda_log, ["/joint_states", "/energy"], block=700):
        for topic, (t_ns, cols) in blk.items():
            parts.setdefault(topic, []).append((t_ns, cols))
            sizes.append(len(t_ns))
    assert len(parts["/joint_states"]) > 3 and max(sizes) < 700 + 1200  # a block: about 700, plus one chunk
    for topic, blocks in parts.items():
        t = np.concatenate([b[0] for b in blocks]) * 1e-9
        np.testing.assert_array_equal(t, full.frames[topic].index.to_numpy())
        for c in full.frames[topic].columns:
            np.testing.assert_array_equal(np.concatenate([b[1][c] for b in blocks]), full.frames[topic][c].to_numpy())


def test_messages_of_other_layouts_are_decoded_one_by_one(tmp_path):
    """/recorded/joint_states is serialized by protobuf itself (zero fields left out, so lengths vary):
    the vectorized reader must still give the per-message decode's columns."""
    from harness.replay import replay

    src = tmp_path / "src.mcap"
    simulate("rr", 1.0, 1e-3, "sine:1:1", src, quiet=True)
    out = tmp_path / "replay.mcap"
    replay(src, "rr", out)
    run = load(out)
    frames, _ = reference(out)
    assert_same(run.frames["/recorded/joint_states"], frames["/recorded/joint_states"])
    assert run.channels["/recorded/joint_states"] == 1001


RSS = """
import json, resource, sys
import harness.log.load as ml
import pandas  # noqa: F401 (imported before the baseline, as load imports it)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
run = ml.load(sys.argv[1], channels=["/joint_states"])
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
df = run.frames["/joint_states"]
print(json.dumps({"grow": (peak - base) * 1024, "arrays": int(df.memory_usage(index=True).sum()), "rows": len(df)}))
"""


def test_one_channel_of_a_60_s_log_needs_memory_for_its_arrays_only(tmp_path):
    """Bound: peak RSS grows by at most 2x the returned arrays plus 24 MB (a chunk's bytes and its
    index, the decoder's per-chunk temporaries). The per-message reader took ~20x the file."""
    out = tmp_path / "long.mcap"
    simulate("panda", 60.0, 1e-3, "sine:3:0.5", out, quiet=True)
    p = subprocess.run([sys.executable, "-c", RSS, str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["rows"] == 60001
    assert r["grow"] < 2 * r["arrays"] + 24 * 2**20, (r, out.stat().st_size)


def test_a_truncated_log_loads_its_prefix_with_the_same_columns(panda_log, tmp_path):
    full = load(panda_log)
    data = panda_log.read_bytes()
    for frac in (0.1, 0.37, 0.5, 0.81, 0.999):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        with pytest.raises(harness.LogError, match="not a complete"):
            load(cut)
        part: Run = load(cut, allow_truncated=True)
        assert part.truncated
        js = part.frames["/joint_states"]
        assert 0 < len(js) <= 5001
        assert_same(js, full.frames["/joint_states"].iloc[: len(js)])
