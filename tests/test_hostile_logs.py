"""Hostile logs: every sample recording cut at many offsets (inside each chunk too) and with random bytes
flipped. `harness.load`, `manip info` and `manip replay` raise LogError (or ReplayError, its message one
line) or return a valid prefix of the recording: never another exception, a MemoryError (sizes read are
bounded by the file and by each chunk's declared size) or a hang."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from harness.log.info import info
from harness.log.load import load
from harness.log.read import LogError, open_source
from harness.replay import ReplayError, replay

ROOT = Path(__file__).resolve().parents[1]
RECORDINGS = sorted((ROOT / "recordings").glob("*.mcap"))


def chunk_offsets(path: Path) -> list[tuple[int, int]]:
    src = open_source(path)
    try:
        assert src.summary is not None
        return [(ci.chunk_start_offset, ci.chunk_length) for ci in src.summary.chunk_indexes]
    finally:
        src.f.close()


def variants(path: Path, rng: random.Random) -> dict[str, bytes]:
    data = path.read_bytes()
    out: dict[str, bytes] = {}
    for cut in sorted({int(len(data) * f) for f in np.linspace(0.0, 1.0, 25, endpoint=False)} | {8, 9, len(data) - 1}):
        out[f"cut {cut}"] = data[:cut]
    for start, length in chunk_offsets(path)[:6]:  # inside the chunk's header, body and end
        for at in (start + 5, start + 40, start + length // 2, start + length - 1):
            out[f"cut {at} (chunk at {start})"] = data[:at]
    for k in range(40):
        b = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(len(b))] ^= rng.randint(1, 255)
        out[f"flip {k}"] = bytes(b)
    return out


def same_prefix(part, full) -> None:  # type: ignore[no-untyped-def]
    """A loaded prefix: each channel's rows are the first rows of the full recording's, bitwise."""
    assert set(part.frames) <= set(full.frames)
    for name, frame in part.frames.items():
        ref = full.frames[name]
        assert len(frame) <= len(ref) and frame.equals(ref.iloc[: len(frame)]), name


@pytest.mark.parametrize("path", RECORDINGS, ids=[p.stem for p in RECORDINGS])
def test_cut_and_flipped_recordings_load_a_valid_prefix_or_raise_log_error(path, tmp_path):
    rng = random.Random(path.stem)
    full = load(path)
    outcomes = {"prefix": 0, "refused": 0}
    for name, data in variants(path, rng).items():
        bad = tmp_path / "bad.mcap"
        bad.write_bytes(data)
        for allow in (False, True):
            try:
                part = load(bad, allow_truncated=allow)
            except LogError as e:
                assert "\n" not in str(e) and str(e), (name, e)
                outcomes["refused"] += 1
                continue
            same_prefix(part, full)
            outcomes["prefix"] += 1
        try:
            text = info(bad)
            assert isinstance(text, str) and text
        except LogError as e:
            assert "\n" not in str(e), (name, e)
    assert outcomes["refused"] > 40 and outcomes["prefix"] > 10, outcomes


def test_replay_of_cut_and_flipped_logs_refuses_or_replays_the_prefix(tmp_path):
    path = ROOT / "recordings" / "rr_falling_stick_slip.mcap"
    rng = random.Random(3)
    cases = variants(path, rng)
    picked = [k for k in cases if "chunk" in k][:4] + [k for k in cases if k.startswith("flip")][:6] + ["cut 8"]
    replayed = refused = 0
    for name in picked:
        bad = tmp_path / "bad.mcap"
        bad.write_bytes(cases[name])
        try:
            err = replay(bad, "rr", tmp_path / "out.mcap", allow_truncated=True)
            assert all(np.isfinite(err["rms"])), name
            replayed += 1
        except (LogError, ReplayError) as e:
            assert "\n" not in str(e) and str(e), (name, e)
            refused += 1
    assert replayed + refused == len(picked) and refused >= 1
