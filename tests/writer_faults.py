"""Log writers that fail, for the tests: module-level functions, so that they pickle into the
writer server (harness.log.background) as the real ``run_log_for`` does."""

from __future__ import annotations

import os
import time
from typing import Any

from harness.simulate import run_log_for


def dying(*args: Any) -> Any:
    """A RunLog whose writer process exits at its first block."""
    log = run_log_for(*args)
    log.log_block = lambda block, events=(): os._exit(3)
    return log


def never_closing(*args: Any) -> Any:
    """A RunLog whose writer process hangs while closing the file."""
    log = run_log_for(*args)
    log.close = lambda: time.sleep(3600)
    return log
