"""What the composed loop measures of itself: state → command latency and deadline misses.

In the composed deployment the state and the command never cross a process boundary, so an
outside subscriber cannot time them (it sees both published after the command is out). The
loop times them itself, on ``time.monotonic()``: from the robot state being in hand (the sim's
step returned; ur_bridge: the RTDE receive returned) to the command being handed to the robot
side, and whether the command was ready before the next tick takes it (a miss: that tick
repeats the previous command, or zero once stale).

Ticks count from the first command (before it the controller is not armed: no command is
expected) plus :data:`WARMUP_S`, as the process deployment's bench leaves out its first
second. At exit the figures go to ``timing_file`` (JSON, :meth:`LoopTiming.summary`);
``comanip bench`` reads them. The latencies of the last :data:`KEEP` ticks are kept for the
percentiles.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final

import numpy as np

KEEP: Final = 1 << 20
"""Ticks whose latency is kept (a ring, 8 MiB): about 17 minutes at 1 kHz."""

WARMUP_S: Final = 1.0
"""Left out after the first command [s]: the first ticks of Python's specialising interpreter
(the bench's process deployment leaves out its first second too)."""


class LoopTiming:
    """Per-tick latency and misses of the composed loop (realtime ticks only)."""

    def __init__(self, warmup_s: float = WARMUP_S) -> None:
        self._latency = np.zeros(KEEP)
        self._warmup = warmup_s
        self._t_first: float | None = None
        self.ticks = 0
        self.misses = 0
        self.unanswered = 0

    def record(self, t_state: float, t_command: float | None, deadline: float) -> None:
        """One tick: state in hand at ``t_state``, command out at ``t_command`` (None: no
        command this tick), the next step at ``deadline`` [s, monotonic]."""
        if self._t_first is None:
            if t_command is None:
                return
            self._t_first = t_state
        if t_state - self._t_first < self._warmup:
            return
        if t_command is None:
            self.unanswered += 1
            self.misses += 1
        else:
            self._latency[self.ticks % KEEP] = t_command - t_state
            self.ticks += 1
            if t_command > deadline:
                self.misses += 1

    def summary(self) -> dict[str, Any]:
        """``{ticks, deadline_misses, unanswered, state_to_command_ms: {p50, p99, max}}``."""
        kept = self._latency[: min(self.ticks, KEEP)] * 1e3
        pct: dict[str, float | None] = {"p50": None, "p99": None, "max": None}
        if kept.size:
            pct = {
                "p50": float(np.percentile(kept, 50)),
                "p99": float(np.percentile(kept, 99)),
                "max": float(kept.max()),
            }
        return {
            "ticks": self.ticks + self.unanswered,
            "deadline_misses": self.misses,
            "unanswered": self.unanswered,
            "state_to_command_ms": pct,
        }

    def write(self, path: Path) -> None:
        """The summary as JSON (``null`` percentiles before any answered tick)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.summary(), indent=2) + "\n", encoding="utf-8")
