"""Progress of long commands: plain lines when the output is not a terminal (a file, a pipe, a
CI log: no carriage return, no escape code), a redrawn bar when it is."""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import Any

import pytest
from comanip.services.progress import Progress, StagedProgress

PLAIN = re.compile(r"^(?P<label>.+): (?P<done>\d+)/(?P<total>\d+) (?P<unit>\w+) \((?P<pct>\d+) %\)")


def test_off_a_terminal_progress_is_plain_lines() -> None:
    out = io.StringIO()  # isatty() is False, as for a file or a pipe
    with Progress("comanip calibrate", 4, "poses", stream=out, plain_every_s=0.0) as bar:
        assert not bar.tty
        for done in range(5):
            bar.update(done, "moving" if done < 4 else "")
        bar.line("a message of the command")
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    progress = [PLAIN.match(line) for line in lines if line != "a message of the command"]
    assert all(progress), lines
    assert [int(m["done"]) for m in progress if m] == [0, 1, 2, 3, 4]
    assert [int(m["pct"]) for m in progress if m] == [0, 25, 50, 75, 100]
    assert "a message of the command" in lines


def test_plain_lines_are_spaced_but_the_last_one_is_written() -> None:
    out = io.StringIO()
    with Progress("comanip soak", 600, "s", stream=out, plain_every_s=3600.0) as bar:
        for done in range(0, 599, 7):
            bar.update(done)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2, lines  # the first update, and the last one on closing
    assert lines[-1].startswith("comanip soak: 595/600 s (99 %)")


def test_nothing_shown_writes_nothing() -> None:
    out = io.StringIO()
    with Progress("comanip experiment contact --worlds", 0, "worlds", stream=out):
        pass
    assert out.getvalue() == ""


def test_on_a_terminal_the_bar_is_redrawn_on_one_line() -> None:
    out = io.StringIO()
    with Progress("run", 10, "ticks", stream=out, tty=True) as bar:
        bar.update(5)
        bar.line("hello")
        bar.update(10)
    text = out.getvalue()
    assert "\r\x1b[K" in text
    assert "[##########----------]" in text  # half-way
    assert "[####################]" in text and "10/10 ticks" in text
    assert "\nhello\n" in text.replace("\r\x1b[K", "\n")
    assert text.endswith("\n")


def test_each_stage_gets_its_own_bar() -> None:
    out = io.StringIO()
    with StagedProgress("comanip experiment contact", stream=out, plain_every_s=0.0) as staged:
        staged("calibration", 3.0, 6.0, "s of the pose plan")
        staged("calibration", 6.0, 6.0, "s of the pose plan")
        staged("run", 250, 500, "ticks")
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("comanip experiment contact calibration: 3/6 s of the pose plan")
    assert lines[1].startswith("comanip experiment contact calibration: 6/6")
    assert lines[2].startswith("comanip experiment contact run: 250/500 ticks (50 %)")
    assert len(lines) == 3


def test_the_bench_command_writes_one_plain_line_a_stage(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from comanip.services.experiments import bench

    from comanip.cli import main

    told: list[str] = []

    def fake_bench(out: Path, config: bench.BenchConfig, progress: Any) -> dict[str, Any]:
        # run_bench's stages, as it announces them (the measuring is not the point here).
        for k in range(bench.stage_count(config)):
            progress(f"stage {k}")
            told.append(f"stage {k}")
        return {}

    monkeypatch.setattr(bench, "run_bench", fake_bench)
    monkeypatch.setattr(bench, "format_table", lambda result: "the table")
    assert main(["bench", "--out", str(tmp_path), "--rates", "50", "100"]) == 0
    out = capsys.readouterr().out
    assert "\r" not in out and "\x1b" not in out
    lines = [line for line in out.splitlines() if line.startswith("comanip bench:")]
    # The calibration (no --params); in process; per deployment (processes, composed) two
    # realtime rates and a lockstep run; two transport floors.
    assert len(told) == 1 + 1 + 2 * (2 + 1) + 2
    assert [line.split(": ", 1)[1].split(" (")[0] for line in lines] == [
        f"{k}/10 stages done" for k in range(11)
    ]
    assert lines[2].endswith("stage 2")
