"""Issue 16's judgement of ``comanip record`` and ``comanip replay``, measured on a whole stack.

``python -m comanip.services.experiments.record_check OUT``:

1. ``comanip up --calibrate auto`` (the realtime sim, experiment 4's scenario) until every
   service is armed;
2. ``comanip record --duration 10`` to ``OUT/live.mcap``; per key, the messages recorded against
   what the publisher sent in that window (the span of the messages' ``seq``: last − first + 1),
   the log times' order, read back with the plain ``mcap`` reader;
3. a fresh router, a second ``comanip record`` on it, ``comanip replay OUT/live.mcap`` into it
   (``OUT/replayed.mcap``); per key, the counts and the median inter-arrival (log time) against
   the recorded one.

Prints a line a key and writes ``OUT/result.json``. Exit 0 when every key's recorded count is
within 1 % of what was sent, the replay delivers every message and every median inter-arrival
is within 10 % of the recorded one.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from ..runtime import Launcher
from .stacks import free_endpoint

RECORD_S = 10.0
ARM_TIMEOUT_S = 300.0

Rows = dict[str, list[tuple[int, int]]]


def _comanip() -> str:
    return str(Path(sys.executable).parent / "comanip")


def read_log(path: Path) -> tuple[Rows, bool]:
    """Each key's (log time [ns], sequence: the message's ``seq``, as the recorder writes it) in
    file order, and whether log times never go back."""
    rows: Rows = {}
    last, monotonic = -1, True
    with path.open("rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            monotonic = monotonic and message.log_time >= last
            last = message.log_time
            rows.setdefault(channel.topic, []).append((message.log_time, message.sequence))
    return rows, monotonic


def _median_gap_ms(rows: list[tuple[int, int]]) -> float:
    gaps = [(b - a) / 1e6 for (a, _), (b, _) in itertools.pairwise(rows)]
    return statistics.median(gaps) if gaps else float("nan")


def _armed(exe: str) -> bool:
    status = subprocess.run([exe, "status"], capture_output=True, text=True, check=False)
    out = status.stdout
    return status.returncode == 0 and "controller" in out and "not armed" not in out


def record_live(out: Path) -> Path:
    """Steps 1 and 2: a realtime stack, armed, recorded for RECORD_S seconds."""
    exe = _comanip()
    with (out / "up.log").open("w") as log:
        up = subprocess.Popen(
            [exe, "up", "--calibrate", "auto"],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        started = time.monotonic()
        while not _armed(exe):
            if time.monotonic() - started > ARM_TIMEOUT_S or up.poll() is not None:
                raise RuntimeError(f"the stack did not arm; see {out / 'up.log'}")
            time.sleep(3.0)
        print(f"armed after {time.monotonic() - started:.0f} s", flush=True)
        live = out / "live.mcap"
        with (out / "record.log").open("w") as log:
            command = [exe, "record", "--out", str(live), "--duration", str(RECORD_S), "--force"]
            subprocess.run(command, stdout=log, stderr=subprocess.STDOUT, check=True)
        return live
    finally:
        os.killpg(up.pid, signal.SIGINT)
        up.wait(60)


def replay_into_fresh_router(live: Path, out: Path) -> Path:
    """Step 3: ``live`` replayed into a router of its own, recorded there."""
    exe, endpoint = _comanip(), free_endpoint()
    replayed = out / "replayed.mcap"
    with Launcher([], workdir=out / "router", listen=endpoint):
        command = [exe, "record", "--out", str(replayed), "--force", "--connect", endpoint]
        recorder = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        assert recorder.stdout is not None
        print(" ", recorder.stdout.readline().strip(), flush=True)  # printed once subscribed
        time.sleep(1.0)
        with (out / "replay.log").open("w") as log:
            replay = [exe, "replay", str(live), "--connect", endpoint]
            subprocess.run(replay, stdout=log, stderr=subprocess.STDOUT, check=True)
        time.sleep(1.0)
        recorder.send_signal(signal.SIGINT)
        recorder.wait(30)
    return replayed


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m comanip.services.experiments.record_check OUT")
        return 2
    out = Path(argv[0])
    out.mkdir(parents=True, exist_ok=True)
    live = record_live(out)
    rows, monotonic = read_log(live)
    ok = monotonic
    result: dict[str, Any] = {"live_monotonic": monotonic, "live": {}, "replay": {}}
    print(f"{live}: {len(rows)} channels, log times monotonic: {monotonic}")
    for key, kept in sorted(rows.items()):
        seqs = [seq for _, seq in kept]
        sent = max(seqs) - min(seqs) + 1
        share = len(kept) / sent
        ok = ok and abs(share - 1.0) <= 0.01
        result["live"][key] = {"recorded": len(kept), "sent_by_seq": sent}
        print(f"  {key:40s} recorded {len(kept):5d} of {sent} sent ({100 * share:.2f} %)")
    replayed = replay_into_fresh_router(live, out)
    again, monotonic_again = read_log(replayed)
    ok = ok and monotonic_again
    print(f"{replayed}: {len(again)} channels, log times monotonic: {monotonic_again}")
    for key, kept in sorted(rows.items()):
        back = again.get(key, [])
        before, after = _median_gap_ms(kept), _median_gap_ms(back)
        change = (after - before) / before
        ok = ok and len(back) == len(kept) and abs(change) <= 0.10
        result["replay"][key] = {
            "recorded": len(kept),
            "replayed": len(back),
            "median_gap_ms": before,
            "median_gap_replayed_ms": after,
        }
        print(
            f"  {key:40s} {len(kept):5d} -> {len(back):5d}  median inter-arrival "
            f"{before:.2f} -> {after:.2f} ms ({100 * change:+.1f} %)"
        )
    (out / "result.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
