"""The text `manip info` prints: from the summary section and the metadata alone (harness.log.read),
without the modules that decode messages, so that it starts quickly on a log of any size."""

from __future__ import annotations

import json
from pathlib import Path


def info(path: str | Path) -> str:
    """The text `manip info` prints: from the summary section and the metadata alone; a file
    without a summary (truncated) is scanned without decoding its messages, and said to be partial."""
    from .read import open_source, read_extras, summary_counts

    src = open_source(path, allow_truncated=True)
    try:
        meta_all, att = read_extras(src)
        counts, spans = summary_counts(src)
    finally:
        src.f.close()
    meta = meta_all.get("manip", {})
    names = json.loads(meta.get("joint_names", "[]"))
    lines = [f"{src.path}", f"  robot: {meta.get('robot', '?')} ({meta.get('n', '?')} joints: {', '.join(names)})"]
    if src.truncated:
        lines.append("  partial: the file has no summary section (truncated?): counts of its readable prefix")
    t0, t1 = spans.get("/joint_states", (0, 0))
    lines.append(f"  duration: {(t1 - t0) * 1e-9:.6g} s ({counts.get('/joint_states', 0)} steps)")
    lines.append("  channels:")
    lines += [f"    {topic:24s} {count:9d} messages" for topic, count in sorted(counts.items())]
    if att:
        lines.append(f"  attachments: {', '.join(att)}")
    lines.append("  metadata:")
    lines += [f"    {k}: {v if len(v) < 200 else v[:200] + '...'}" for k, v in meta.items()]
    return "\n".join(lines)
