"""`make demo`: the kernel demo until the FMU lands: the lecture's RR arm, M, V, G at a state."""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main(["dynamics", "rr", "--q", "0.3 0.8", "--qd", "0.5 -0.2"]))
