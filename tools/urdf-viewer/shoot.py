"""Screenshots of the arm as a log's URDF draws it, in headless Chromium (three.js + urdf-loader):
the same URDF and joint names Foxglove's 3D panel gets. `make arm-pictures` installs what it needs.

    python tools/urdf-viewer/shoot.py LOG.mcap OUT.png [T]     # the arm at log time T (default: middle)
"""

from __future__ import annotations

import functools
import http.server
import json
import subprocess
import sys
import tempfile
import threading
import urllib.parse
from pathlib import Path

import numpy as np

from harness.log.load import load

HERE = Path(__file__).resolve().parent
FLAGS = [  # as the machine's notes say: no GPU, no sandbox as root, no background networking
    "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--window-size=800,600", "--virtual-time-budget=8000",
]  # fmt: skip


class Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


def shoot(log: Path, png: Path, t: float | None = None) -> Path:
    run = load(log)
    k = len(run.t) // 2 if t is None else int(np.searchsorted(run.t, t))
    q = dict(zip(run.joint_names, map(float, run.array("/joint_states", "q")[k]), strict=True))
    (HERE / "robot.urdf").write_bytes(run.attachments["robot.urdf"])
    handler = functools.partial(Quiet, directory=str(HERE))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_port}/index.html?urdf=robot.urdf&q={urllib.parse.quote(json.dumps(q))}"
    with tempfile.TemporaryDirectory() as profile:
        cmd = ["chromium", *FLAGS, f"--user-data-dir={profile}", f"--screenshot={png.resolve()}", url]
        subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    server.shutdown()
    return png


if __name__ == "__main__":
    print(shoot(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) > 3 else None))
