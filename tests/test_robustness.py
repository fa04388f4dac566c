"""Robustness over worlds: statistics, the judgement, failures, robustness.json, the command.

A fake per-world runner stands in for the sim in all but the last test, which runs two short
worlds of experiment 2 for real.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest
from comanip.services.experiments.robustness import (
    WORLD_LOG,
    WorldRunError,
    describe,
    run_world_subprocess,
    run_worlds,
    world_directory,
)
from comanip.services.lab.json_files import read_metrics
from comanip.services.lab.judgements import JUDGEMENTS
from comanip.services.lab.report import metric_bars, metric_value
from comanip.services.lab.robustness import (
    ROBUSTNESS_FILE,
    WorldOutcome,
    metric_names,
    robustness_report,
    summarise,
    with_derived,
)
from comanip.services.lab.robustness_tables import (
    figure_name,
    format_robustness_table,
    results_markdown,
)
from comanip.services.lab.scenario_io import EXPERIMENTS, default_scenario, default_scenarios
from comanip.services.lab.world_tolerances import WorldTolerances
from comanip.services.lab.worlds import WORLD_SEED_STRIDE

from comanip import cli
from comanip.errors import NotIdentifiableError, ParameterError
from comanip.scenario import Scenario
from comanip.scenario_toml import save_scenario

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MetricsOf = Callable[[int, Sequence[Scenario]], Mapping[str, Any]]

# ---------------------------------------------------------------------------------------------
# Statistics in the bad direction


def test_statistics_of_a_metric_where_large_is_bad() -> None:
    values = [float(v) for v in range(1, 21)]  # 1 … 20
    stats = summarise(values[::-1], "<=")
    # 95 % of 20 worlds is 19: p95 is the 19th best, the second worst; p50 the 10th.
    assert (stats.p50, stats.p95, stats.worst) == (10.0, 19.0, 20.0)
    assert stats.worst_world == 0 and stats.n_finite == 20


def test_statistics_of_a_metric_where_small_is_bad() -> None:
    values = [float(v) for v in range(1, 21)]
    stats = summarise(values, ">=")
    assert (stats.p50, stats.p95, stats.worst) == (11.0, 2.0, 1.0)
    assert stats.worst_world == 0


def test_a_missing_value_is_the_worst_and_one_in_twenty_still_leaves_a_p95() -> None:
    values = [1.0] * 20
    values[7] = math.nan
    stats = summarise(values, "<=")
    assert stats.p95 == 1.0 and stats.worst == math.inf and stats.worst_world == 7
    assert stats.n_finite == 19
    values[3] = math.nan
    assert summarise(values, "<=").p95 == math.inf
    small_is_bad = summarise([5.0, math.nan], ">=")
    assert small_is_bad.worst == -math.inf and small_is_bad.worst_world == 1


def test_one_world_is_its_own_p50_p95_and_worst() -> None:
    assert summarise([0.3], "<=")[:4] == (0.3, 0.3, 0.3, 0)
    with pytest.raises(ParameterError):
        summarise([], "<=")


# ---------------------------------------------------------------------------------------------
# Fake worlds


def contact_metrics(force_error: float, angle: float = 0.1, settle: float = 2.0) -> dict[str, Any]:
    return {
        "setpoint_N": 6.0,
        "contact_made": True,
        "initial_angle_deg": 19.0,
        "contact_time_s": 2.3,
        "setpoint_reached_s": 2.6,
        "settle_time_s": settle,
        "steady_force_error_N": force_error,
        "steady_angle_deg": angle,
        "first_contact_peak_force_N": 6.3,
        "overshoot_N": 0.2,
        "params_source": "identified",
    }


def multi_metrics(violation: float, lost: bool, angle: float) -> dict[str, Any]:
    return {
        "max_region_violation_m": violation,
        "boundary_approaches": 6,
        "boundary_force_peaks": 6,
        "approaches_without_peak": 0,
        "false_boundary_peaks": 0,
        "contact_lost": lost,
        "contact_separations": 0,
        "force_rms_error_N": 0.1,
        "max_angle_deg": angle,
        "cruise_max_angle_deg": angle,
        "params_source": "identified",
    }


def compensation_metrics(scenario: Scenario, factor: float) -> dict[str, Any]:
    sigma_f, sigma_t = scenario.tool_sensor.noise_force, scenario.tool_sensor.noise_torque
    return {
        "rms_force_N": [factor * sigma_f] * 3,
        "rms_torque_Nm": [factor * sigma_t] * 3,
        "max_force_error_N": 4 * sigma_f,
        "max_torque_error_Nm": 4 * sigma_t,
        "noise_force_N": sigma_f,
        "noise_torque_Nm": sigma_t,
        "params_source": "identified",
    }


def fake_runner(metrics_of: MetricsOf, fail: Mapping[int, Exception] | None = None) -> Any:
    """A per-world runner: the world's index from its seed, metrics from ``metrics_of``."""
    calls: list[tuple[str, int, Path]] = []

    def run(experiment: str, scenarios: Sequence[Scenario], out: Path) -> Mapping[str, Any]:
        index = scenarios[0].seed % WORLD_SEED_STRIDE
        calls.append((experiment, scenarios[0].seed, out))
        if fail and index in fail:
            raise fail[index]
        return metrics_of(index, scenarios)

    run.calls = calls
    return run


def _study(
    tmp_path: Path,
    experiment: str,
    metrics_of: MetricsOf,
    *,
    n_worlds: int = 20,
    seed: int = 1,
    fail: Mapping[int, Exception] | None = None,
) -> tuple[dict[str, Any], Any]:
    runner = fake_runner(metrics_of, fail)
    report = run_worlds(
        experiment,
        default_scenarios(experiment),
        tmp_path,
        n_worlds=n_worlds,
        seed=seed,
        jobs=2,
        run_world=runner,
    )
    return report, runner


def _judgement(report: Mapping[str, Any], metric: str) -> Mapping[str, Any]:
    return next(line for line in report["judgements"] if line["metric"] == metric)


# ---------------------------------------------------------------------------------------------
# The study, its file and its figures


def test_a_study_writes_the_documented_layout(tmp_path: Path) -> None:
    errors = [0.01, 0.05, 0.02, 0.08, 0.03]
    report, runner = _study(
        tmp_path, "contact", lambda k, _: contact_metrics(errors[k]), n_worlds=5, seed=2
    )
    on_disk = json.loads((tmp_path / ROBUSTNESS_FILE).read_text(encoding="utf-8"))
    assert on_disk["experiment"] == "contact" and on_disk["n_worlds"] == 5
    assert on_disk["seed"] == 2 and on_disk["seed_scheme"] == "seed * 1000 + index"
    assert on_disk["tolerances"] == WorldTolerances().model_dump(mode="json")
    assert sorted(seed for _, seed, _ in runner.calls) == [2000, 2001, 2002, 2003, 2004]
    assert {out.name for _, _, out in runner.calls} == {f"world_0{k}" for k in range(5)}
    stats = on_disk["metrics"]["steady_force_error_N"]
    assert set(stats) == {
        "p50",
        "p95",
        "worst",
        "worst_world",
        "relation",
        "n_finite",
        "bar",
        "paper",
    }
    assert (stats["worst"], stats["worst_world"], stats["p50"]) == (0.08, 3, 0.03)
    assert stats["bar"] == 0.1 and stats["paper"] == 0.2 and stats["relation"] == "<="
    assert on_disk["metrics"]["initial_angle_deg"]["relation"] == ">="
    assert on_disk["metrics"]["initial_angle_deg"]["bar"] == 18.5
    worlds = on_disk["worlds"]
    assert [w["index"] for w in worlds] == list(range(5))
    for world in worlds:
        assert set(world) == {
            "index",
            "seed",
            "directory",
            "world_vs_nominal",
            "world",
            "params_source",
            "metrics",
            "error",
            "wall_time_s",
        }
        assert world["error"] is None and world["params_source"] == "identified"
        assert world["seed"] == 2000 + world["index"]
        assert set(world["metrics"]) == set(on_disk["metrics"])
    assert worlds[0]["world_vs_nominal"] != worlds[1]["world_vs_nominal"]
    assert on_disk["passed"] is True and report["passed"] is True
    for metric in on_disk["metrics"]:
        png = tmp_path / figure_name(metric)
        assert png.read_bytes()[:8] == PNG_SIGNATURE, metric


def test_a_failed_world_is_recorded_and_the_study_goes_on(tmp_path: Path) -> None:
    failure = NotIdentifiableError("the poses span one orientation")
    report, runner = _study(
        tmp_path, "contact", lambda k, _: contact_metrics(0.02 + 0.001 * k), fail={7: failure}
    )
    assert len(runner.calls) == 20
    world = report["worlds"][7]
    assert world["error"] == "NotIdentifiableError: the poses span one orientation"
    assert world["params_source"] is None
    assert all(math.isnan(v) for v in world["metrics"].values())
    assert report["failed_worlds"] == 1
    stats = report["metrics"]["steady_force_error_N"]
    assert stats["worst"] == math.inf and stats["worst_world"] == 7
    assert stats["p95"] == pytest.approx(0.02 + 0.001 * 19)  # one of 20 may fail the p95
    assert report["passed"]
    on_disk = json.loads((tmp_path / ROBUSTNESS_FILE).read_text(encoding="utf-8"))
    assert on_disk["metrics"]["steady_force_error_N"]["worst"] is None
    assert on_disk["worlds"][7]["error"].startswith("NotIdentifiableError")
    table = format_robustness_table(report)
    assert "world 7 (seed 1007) failed: NotIdentifiableError" in table
    assert "1/20 worlds failed" in table


def test_two_worlds_in_twenty_without_a_value_fail_a_p95(tmp_path: Path) -> None:
    def metrics_of(k: int, _: Sequence[Scenario]) -> Mapping[str, Any]:
        return contact_metrics(0.02, settle=math.nan if k in (4, 9) else 2.0)

    report, _ = _study(tmp_path, "contact", metrics_of)
    settle = _judgement(report, "settle_time_s")
    assert settle["value"] == math.inf and not settle["passed"]
    assert _judgement(report, "steady_force_error_N")["passed"]
    assert not report["passed"]
    assert report["metrics"]["settle_time_s"]["n_finite"] == 18


def test_contact_fails_when_more_than_one_world_in_twenty_misses_a_bar(tmp_path: Path) -> None:
    def metrics_of(k: int, _: Sequence[Scenario]) -> Mapping[str, Any]:
        return contact_metrics(0.15 if k in (0, 1) else 0.05, angle=0.35 if k == 2 else 0.1)

    report, _ = _study(tmp_path, "contact", metrics_of)
    assert not _judgement(report, "steady_force_error_N")["passed"]
    assert _judgement(report, "steady_angle_deg")["passed"]  # one world over: p95 holds
    assert report["metrics"]["steady_angle_deg"]["worst_world"] == 2


def test_multi_is_judged_on_its_worst_world(tmp_path: Path) -> None:
    def metrics_of(k: int, _: Sequence[Scenario]) -> Mapping[str, Any]:
        return multi_metrics(0.001, lost=k == 13, angle=1.5)

    report, _ = _study(tmp_path, "multi", metrics_of)
    lost = _judgement(report, "contact_lost")
    assert lost["statistic"] == "worst" and not lost["passed"]
    assert report["metrics"]["contact_lost"]["worst_world"] == 13
    assert report["metrics"]["contact_lost"]["p95"] == 0.0
    assert _judgement(report, "max_region_violation_m")["passed"]
    assert _judgement(report, "max_angle_deg")["passed"]
    assert not report["passed"]


def test_compensation_is_judged_in_each_worlds_own_sigma(tmp_path: Path) -> None:
    def metrics_of(k: int, scenarios: Sequence[Scenario]) -> Mapping[str, Any]:
        return compensation_metrics(scenarios[0], 2.1 if k in (3, 5) else 1.9)

    report, _ = _study(tmp_path, "compensation", metrics_of)
    stats = report["metrics"]["rms_force_per_sigma[x]"]
    assert stats["p50"] == pytest.approx(1.9) and stats["worst"] == pytest.approx(2.1)
    for axis in "xyz":
        for key in ("rms_force_per_sigma", "rms_torque_per_sigma"):
            line = _judgement(report, f"{key}[{axis}]")
            assert line["limit"] == 2.0 and not line["passed"]
    # The worlds' σ differ (the noise scale is drawn), so the raw RMS has no single bar.
    sigmas = {w["world"]["tool_noise_force_N"] for w in report["worlds"]}
    assert len(sigmas) == 20
    assert report["metrics"]["rms_force_N[x]"]["bar"] is None
    assert report["metrics"]["rms_force_N[x]"]["paper"] == 0.02


def test_compensation_within_two_sigma_in_every_world_passes(tmp_path: Path) -> None:
    report, _ = _study(
        tmp_path, "compensation", lambda _, s: compensation_metrics(s[0], 1.9), n_worlds=4
    )
    assert report["passed"]


def test_guiding_reads_the_circle_and_the_line(tmp_path: Path) -> None:
    def metrics_of(k: int, scenarios: Sequence[Scenario]) -> Mapping[str, Any]:
        assert [s.operator.path for s in scenarios] == ["circle", "line"]
        assert scenarios[0].rig == scenarios[1].rig  # one world for both runs
        circle, line = 0.001 + 0.0001 * k, 0.006 if k == 11 else 0.0005
        return {
            "circle": {"max_deviation_m": circle, "max_deviation_3d_m": circle},
            "line": {"max_deviation_m": line, "max_deviation_3d_m": line},
            "params_source": "identified",
        }

    report, _ = _study(tmp_path, "guiding", metrics_of)
    assert report["metrics"]["circle.max_deviation_3d_m"]["worst_world"] == 19
    assert report["metrics"]["line.max_deviation_3d_m"]["worst_world"] == 11
    assert all(line["passed"] for line in report["judgements"])  # 1 world of 20 over 5 mm
    assert (tmp_path / "robustness_circle.max_deviation_3d_m.png").is_file()


def test_worlds_run_in_parallel_up_to_the_jobs(tmp_path: Path) -> None:
    jobs = 3
    together = threading.Barrier(jobs, timeout=30.0)

    def run(experiment: str, scenarios: Sequence[Scenario], out: Path) -> Mapping[str, Any]:
        together.wait()  # breaks (and fails this world) unless `jobs` worlds run at once
        return contact_metrics(0.01)

    report = run_worlds(
        "contact", default_scenarios("contact"), tmp_path, n_worlds=6, jobs=jobs, run_world=run
    )
    assert report["failed_worlds"] == 0, [w["error"] for w in report["worlds"]]


def test_bad_study_parameters_are_refused(tmp_path: Path) -> None:
    bases = default_scenarios("contact")
    runner = fake_runner(lambda k, _: contact_metrics(0.01))
    for kwargs in ({"n_worlds": 0}, {"n_worlds": 1001}, {"n_worlds": 2, "seed": -1}):
        with pytest.raises(ParameterError):
            run_worlds("contact", bases, tmp_path, run_world=runner, **kwargs)
    with pytest.raises(ParameterError):
        run_worlds("contact", bases, tmp_path, n_worlds=2, jobs=0, run_world=runner)
    with pytest.raises(ParameterError):
        run_worlds("contact", [], tmp_path, n_worlds=2, run_world=runner)
    assert runner.calls == []


def test_the_table_names_each_metric_its_worst_world_and_the_verdict(tmp_path: Path) -> None:
    report, _ = _study(
        tmp_path, "contact", lambda k, _: contact_metrics(0.2 if k < 3 else 0.01), n_worlds=10
    )
    table = format_robustness_table(report)
    row = next(line for line in table.splitlines() if line.startswith("steady_force_error_N"))
    assert "0.2 (0)" in row and "<= 0.1" in row and "p95" in row and row.endswith("FAIL")
    assert "2/3 judgements passed; 0/10 worlds failed" in table
    assert describe(
        WorldOutcome(3, 1003, (), None, "CalibrationRejectedError: fit", 12.0, "world_03")
    ) == ("world 3 (seed 1003) in 12 s: failed: CalibrationRejectedError: fit")


# ---------------------------------------------------------------------------------------------
# The judgement and the report's bars


def _sample_metrics(experiment: str) -> Mapping[str, Any]:
    scenario = default_scenario(experiment)
    sample: dict[str, Mapping[str, Any]] = {
        "compensation": compensation_metrics(scenario, 1.0),
        "contact": contact_metrics(0.01),
        "guiding": {
            path: {
                "max_deviation_m": 0.001,
                "max_deviation_3d_m": 0.001,
                "max_out_of_plane_m": 0.0002,
                "max_lag_s": 0.5,
            }
            for path in ("circle", "line")
        },
        "multi": multi_metrics(0.0, lost=False, angle=1.0),
    }
    return sample[experiment]


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_judgement_points_the_way_its_bar_does(experiment: str) -> None:
    metrics = _sample_metrics(experiment)
    relations = {bar.metric: bar.relation for bar in metric_bars(experiment, metrics)}
    names = metric_names(experiment)
    for judgement in JUDGEMENTS[experiment]:
        assert judgement.metric in names
        if judgement.metric in relations:
            assert judgement.relation == relations[judgement.metric]
        assert math.isfinite(metric_value(with_derived(experiment, metrics), judgement.metric))


def test_the_issue_judgement_is_written_once() -> None:
    assert {j.metric: (j.statistic, j.limit) for j in JUDGEMENTS["contact"]} == {
        "steady_force_error_N": ("p95", 0.1),
        "steady_angle_deg": ("p95", 0.3),
        "settle_time_s": ("p95", 4.0),
    }
    assert {j.metric: (j.statistic, j.limit) for j in JUDGEMENTS["multi"]} == {
        "max_region_violation_m": ("worst", 0.005),
        "contact_lost": ("worst", 0.0),
        "max_angle_deg": ("p95", 2.0),
    }
    assert {j.statistic for j in JUDGEMENTS["guiding"]} == {"p95"}
    assert len(JUDGEMENTS["compensation"]) == 6


def test_a_report_needs_worlds() -> None:
    with pytest.raises(ParameterError):
        robustness_report("contact", 0, WorldTolerances(), [])
    with pytest.raises(ParameterError):
        robustness_report("nonsense", 0, WorldTolerances(), [])


def test_world_folders_sort_by_index() -> None:
    assert world_directory(3, 20) == "world_03"
    assert world_directory(7, 1000) == "world_007"


# ---------------------------------------------------------------------------------------------
# The command


def test_the_command_refuses_bad_world_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "out")
    assert cli.main(["experiment", "contact", "--worlds", "0", "--out", out]) == 2
    assert "--worlds 0" in capsys.readouterr().err
    assert cli.main(["experiment", "contact", "--seed", "1", "--out", out]) == 2
    assert "--seed needs --worlds" in capsys.readouterr().err
    params = tmp_path / "params.json"
    params.write_text("{}")
    assert cli.main(["experiment", "contact", "--worlds", "2", "--params", str(params)]) == 2
    assert "exclude each other" in capsys.readouterr().err
    bad = tmp_path / "tolerances.toml"
    bad.write_text("mass_rel = 0.7\n")
    assert cli.main(["experiment", "contact", "--worlds", "2", "--tolerances", str(bad)]) == 2
    assert "mass_rel" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_world_whose_process_writes_no_metrics_fails_with_its_last_line(tmp_path: Path) -> None:
    # Experiment 4 in a scenario without a safe region stops before it calibrates.
    no_region = default_scenario("contact")
    with pytest.raises(WorldRunError, match="needs a safe region"):
        run_world_subprocess("multi", [no_region], tmp_path / "w", timeout_s=120.0)
    assert (tmp_path / "w" / WORLD_LOG).is_file()
    assert (tmp_path / "w" / "scenario_0.toml").is_file()


#: Longest wall time the end-to-end study may take here [s] (two worlds, ~35 s on 2 cores).
E2E_TIMEOUT_S = 300.0
E2E_DURATION_S = 3.0


def test_two_short_worlds_of_experiment_2_end_to_end(tmp_path: Path) -> None:
    """The real thing: calibration and run in two drawn worlds, in parallel processes."""
    short = default_scenario("contact").model_copy(update={"duration_s": E2E_DURATION_S})
    scenario_file = save_scenario(short, tmp_path / "short.toml")
    out = tmp_path / "study"
    start = time.monotonic()
    study = ("--scenario", str(scenario_file), "--worlds", "2", "--seed", "5", "--jobs", "2")
    done = subprocess.run(
        [sys.executable, "-m", "comanip.cli", "experiment", "contact", *study, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=E2E_TIMEOUT_S,
        check=False,
    )
    print(f"two worlds of contact ({E2E_DURATION_S} s each): {time.monotonic() - start:.0f} s")
    assert done.returncode in (0, 1), done.stdout + done.stderr  # 1: a judgement failed
    report = json.loads((out / ROBUSTNESS_FILE).read_text(encoding="utf-8"))
    assert report["n_worlds"] == 2 and report["failed_worlds"] == 0, done.stdout
    assert [w["seed"] for w in report["worlds"]] == [5000, 5001]
    assert report["worlds"][0]["world_vs_nominal"] != report["worlds"][1]["world_vs_nominal"]
    for world in report["worlds"]:
        assert world["params_source"] == "identified"
        assert world["metrics"]["contact_made"] == 1.0
        metrics = read_metrics(out / world["directory"])
        assert metrics["world_vs_nominal"] == world["world_vs_nominal"]
    assert (done.returncode == 0) == report["passed"]
    assert "judgements passed" in done.stdout


def test_the_readme_table_is_made_from_the_reports(tmp_path: Path) -> None:
    """One row per judgement with the study's own figures, and what does not hold in bold."""

    def metrics_of(k: int, _: Sequence[Scenario]) -> Mapping[str, Any]:
        return multi_metrics(0.001 * (k % 3), lost=k == 13, angle=1.0 + 0.01 * k)

    report, _ = _study(tmp_path, "multi", metrics_of)
    table = results_markdown([report]).splitlines()
    assert len(table) == 2 + len(JUDGEMENTS["multi"])
    lost = next(row for row in table if "`contact_lost`" in row)
    assert lost.startswith("|  |") and lost.endswith("| **no** |")
    assert "(13)" in lost  # the worst world
    angle = next(row for row in table if "`max_angle_deg`" in row)
    assert "| 1.18 |" in angle and angle.endswith("| yes |")  # p95 of 1.00 ... 1.19
    assert table[2].startswith("| multi (20 worlds, seed 1) |")
