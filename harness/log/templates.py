"""Protobuf messages of fixed shape serialized for many rows at once with numpy.

A message whose fields are doubles and timestamps (JointStates, FrameTransforms,
PoseInFrame with fixed names; and a last packed field of bools, or of sint32 in -63..63, one byte each)
serializes to the same bytes up to those values, once
the timestamps' varints have a fixed width. So: serialize a prototype (made by the
protobuf library itself) whose doubles and timestamps hold unique sentinels, find the
sentinels' byte offsets, and write a block of rows into copies of that template.
Timestamps are written as 5-byte varints (valid, non-minimal encodings, which protobuf
parsers accept), so sec < 2^35 and nanos < 10^9 fit.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence

import numpy as np

SENTINEL_BASE = 2**28  # a varint of 5 bytes


def varint5(x: np.ndarray) -> np.ndarray:
    """x.shape + (5,) uint8: x as 5-byte varints."""
    x = x.astype(np.uint64)
    out = np.empty((*x.shape, 5), dtype=np.uint8)
    for k in range(4):
        out[..., k] = ((x >> np.uint64(7 * k)) & np.uint64(0x7F)) | np.uint64(0x80)
    out[..., 4] = (x >> np.uint64(28)) & np.uint64(0x7F)
    return out


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


class Template:
    """build(put_double, put_stamp) fills a prototype message: put_double(column) returns a sentinel double
    to assign, put_stamp(column_sec, column_nsec) returns (sec, nsec) sentinels. The template then maps
    block columns to byte offsets."""

    def __init__(
        self,
        build: Callable[[Callable[[int], float], Callable[[int, int], tuple[int, int]]], bytes],
        tail_bools: Sequence[int] = (),
        tail_sints: Sequence[int] = (),
    ) -> None:
        """``tail_bools``: block columns written as the message's last bytes, one bool each (a packed
        repeated bool as the last field, which ``build`` fills with as many flags). ``tail_sints``: the
        same for a packed repeated sint32 of small values (zigzag varints of one byte: -63..63), which
        ``build`` fills with as many 1s."""
        if len(tail_bools) and len(tail_sints):
            raise ValueError("template: one packed tail field, of bools or of sint32")
        self._bool_cols = np.array(tail_bools, dtype=np.intp)
        self._sint_cols = np.array(tail_sints, dtype=np.intp)
        doubles: list[tuple[float, int]] = []
        stamps: list[tuple[int, int]] = []

        def put_double(col: int) -> float:
            v = 1.0e9 + 0.25 * len(doubles) + 0.125  # distinct, exactly representable
            doubles.append((v, col))
            return v

        def put_stamp(col_sec: int, col_nsec: int) -> tuple[int, int]:
            k = len(stamps)
            stamps.append((SENTINEL_BASE + 2 * k, col_sec))
            stamps.append((SENTINEL_BASE + 2 * k + 1, col_nsec))
            return SENTINEL_BASE + 2 * k, SENTINEL_BASE + 2 * k + 1

        data = build(put_double, put_stamp)
        self.template = np.frombuffer(data, dtype=np.uint8)
        self.doubles: list[tuple[int, int]] = []
        for v, col in doubles:
            off = data.find(struct.pack("<d", v))
            if off < 0 or data.find(struct.pack("<d", v), off + 1) >= 0:
                raise ValueError("template: a double sentinel is missing or ambiguous")
            self.doubles.append((off, col))
        self.stamps: list[tuple[int, int]] = []
        for v, col in stamps:
            pat = _varint(v)
            off = data.find(pat)
            if len(pat) != 5 or off < 0 or data.find(pat, off + 1) >= 0:
                raise ValueError("template: a timestamp sentinel is missing or ambiguous")
            self.stamps.append((off, col))
        # one fancy-indexed write per kind: byte positions of every double and every timestamp
        self._dbl_cols = np.array([c for _, c in self.doubles], dtype=np.intp)
        self._dbl_bytes = (np.array([o for o, _ in self.doubles], dtype=np.intp)[:, None] + np.arange(8)).ravel()
        self._stamp_cols = np.array([c for _, c in self.stamps], dtype=np.intp)  # in the template's order
        self._stamp_bytes = (np.array([o for o, _ in self.stamps], dtype=np.intp)[:, None] + np.arange(5)).ravel()

    def fill(self, block: np.ndarray, stamps: np.ndarray) -> np.ndarray:
        """(rows, bytes) uint8: the messages of every row. Double columns index ``block`` (float64),
        timestamp columns index ``stamps``: (rows, columns, 5) varints, see varint5 (computed once for
        all the templates of a block)."""
        rows = block.shape[0]
        out = np.tile(self.template, (rows, 1))
        if len(self._dbl_cols):
            vals = np.ascontiguousarray(block[:, self._dbl_cols], dtype="<f8")
            out[:, self._dbl_bytes] = vals.view(np.uint8).reshape(rows, -1)
        if len(self._stamp_cols):
            out[:, self._stamp_bytes] = stamps[:, self._stamp_cols, :].reshape(rows, -1)
        if len(self._bool_cols):
            out[:, out.shape[1] - len(self._bool_cols) :] = block[:, self._bool_cols] != 0
        if len(self._sint_cols):
            v = block[:, self._sint_cols].astype(np.int64)
            out[:, out.shape[1] - len(self._sint_cols) :] = np.where(v >= 0, 2 * v, -2 * v - 1)  # zigzag
        return out
