"""Runs issue 11's surfaces through the whole stack and prints their figures.

``python -m comanip.services.experiments.surfaces OUT [NAME ...]``: each scenario of
:func:`comanip.services.lab.surfaces.all_scenarios` (or the named ones) through
:func:`~.runner.run_scenario` (calibrated in its world first), its
:func:`~comanip.services.lab.surface_metrics.surface_metrics` and the faults the services
latched written to ``OUT/NAME/surface_metrics.json``, one line a run printed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from ..lab.json_files import write_json
from ..lab.surface_metrics import surface_metrics
from ..lab.surfaces import all_scenarios
from .runner import SERVICES, run_scenario


def latched_faults(workdir: Path) -> dict[str, list[str]]:
    """Each service's latched fault codes at the end of a run in ``workdir``."""
    out: dict[str, list[str]] = {}
    for name in SERVICES:
        path = workdir / f"{name}.faults.json"
        if path.exists():
            codes = json.loads(path.read_text(encoding="utf-8")).get("faults", {})
            if codes:
                out[name] = sorted(codes)
    return out


def run_one(name: str, out: Path) -> dict[str, Any]:
    scenario = all_scenarios()[name]
    workdir = out / name
    result = run_scenario(scenario, workdir / "run")
    metrics = surface_metrics(result.recording, scenario.task.force_setpoint)
    metrics["faults"] = latched_faults(workdir / "run")
    result.recording.save(workdir)
    write_json(workdir / "surface_metrics.json", metrics)
    return metrics


def line(name: str, m: dict[str, Any]) -> str:
    a = m["angle_deg"]
    lost = "no" if not m["contact_lost"] else f"at {m['contact_lost_at_s']:.2f} s"
    return (
        f"{name:22s} peak {m['peak_force_N']:7.1f} N  >2fd {m['over_2fd_s']:5.2f} s  "
        f"err rms {m['force_error_rms_N']:5.2f} max {m['force_error_max_N']:6.2f} N  "
        f"angle p50 {a['p50']:5.2f} p95 {a['p95']:5.2f} max {a['max']:5.2f}°  "
        f"sliding {m['sliding_s']:4.1f} s  lost {lost}  faults {m['faults']}"
    )


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m comanip.services.experiments.surfaces OUT [NAME ...]")
        return 2
    out = Path(argv[0])
    known = list(all_scenarios())
    names = argv[1:] or known
    unknown = [name for name in names if name not in known]
    if unknown:
        print(f"unknown surface run(s) {', '.join(unknown)}; known: {', '.join(known)}")
        return 2
    for name in names:
        print(line(name, run_one(name, out)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
