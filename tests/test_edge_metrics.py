"""Edge figures (comanip.services.lab.edge_metrics) on synthetic recordings with known answers,
the guiding bars they feed, the hand letting go, and the edge scenario files kept current."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from comanip.services.lab.edge_metrics import edge_metrics
from comanip.services.lab.edge_scenarios import edge_scenarios
from comanip.services.lab.metrics import LinePath
from comanip.services.lab.recording import Recording
from comanip.services.lab.report import check_bars, format_table
from comanip.services.sim.operator import Operator

from comanip.scenario_operator import Operator as OperatorSettings
from comanip.scenario_toml import dump_scenario, load_scenario
from comanip.ur5 import Q_HOME

DT = 0.008
START = np.array([0.5, 0.1, 0.25])
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios" / "edges"


def _recording(
    *, flip: bool = False, dive_m: float = 0.0, release_s: float = 8.0, creep_s: float = 0.0
) -> tuple[Recording, LinePath]:
    """A pull along +x at 0.05 m/s from t = 1 s; the tool stops at x = 0.2 m (t = 5 s, where
    w_edge drops to 0); the hand's force rises 8 → 40 N while it stands, 0 after release.
    ``creep_s``: the joints still move this long after release."""
    t = np.arange(0.0, 10.0, DT)
    s = np.clip((t - 1.0) * 0.05, 0.0, 0.2)
    target = START + np.outer(np.clip((t - 1.0) * 0.05, 0.0, 0.4), [1.0, 0.0, 0.0])
    tip = START + np.outer(s, [1.0, 0.0, 0.0])
    tip[:, 2] -= dive_m * np.clip((t - 5.0) / 2.0, 0.0, 1.0)
    weight = np.where(t < 5.0, 1.0, 0.0)
    force = np.where(t < 5.0, 8.0, 8.0 + 32.0 * np.clip((t - 5.0) / 2.0, 0.0, 1.0))
    force[t >= release_s] = 0.0
    q = np.tile(Q_HOME, (t.size, 1))
    q[:, 1] = -math.pi / 3.0  # the upper arm raised: q₃ crossing 0 keeps ρ > 0
    q[:, 2] = np.where(flip & (t > 6.0), -0.1, 0.5)
    qd = np.zeros((t.size, 6))
    qd[(t > 1.0) & (t < 5.0), 0] = 0.2
    qd[(t >= release_s) & (t < release_s + creep_s), 0] = 0.05
    columns = {
        "t": t,
        "q": q,
        "qd": qd,
        "p_contact": tip,
        "f_handle_true": np.column_stack([force, np.zeros((t.size, 5))]),
        "target": target,
        "edge_weight": weight,
    }
    return Recording.from_columns(columns), LinePath(START, np.array([1.0, 0.0, 0.0]), 0.4)


def test_figures_of_a_stop_at_the_edge() -> None:
    rec, path = _recording()
    m = edge_metrics(rec, path)
    assert m["edge_felt"]
    assert m["edge_time_s"] == pytest.approx(5.0, abs=DT)
    assert m["edge_handle_force_N"] == pytest.approx(8.0)
    assert m["peak_handle_force_N"] == pytest.approx(40.0)
    assert m["force_rise_N"] == pytest.approx(32.0)
    assert m["max_deviation_3d_to_edge_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["max_height_change_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["configuration_flips"] == 0
    assert m["max_joint_speed_rad_s"] == pytest.approx(0.2)
    assert m["stop_time_s"] == pytest.approx(8.0, abs=DT)
    assert m["rest_time_s"] == pytest.approx(0.0, abs=1e-12)


def test_a_dive_a_flip_and_a_creep_are_counted() -> None:
    rec, path = _recording(flip=True, dive_m=0.09, creep_s=0.7)
    m = edge_metrics(rec, path)
    assert m["max_height_change_m"] == pytest.approx(0.09)
    assert m["max_deviation_3d_m"] == pytest.approx(0.09)
    assert m["max_deviation_3d_to_edge_m"] == pytest.approx(0.0, abs=1e-12)  # dived after it
    assert m["flipped"] == ["elbow"]
    assert m["rest_time_s"] == pytest.approx(0.7, abs=DT)
    metrics = {"line": {**_guiding_figures(), "edge": dict(m)}}
    failed = {name for name, _, _, passed in check_bars("guiding", metrics) if not passed}
    assert failed == {
        "line.edge.configuration_flips",
        "line.edge.max_height_change_m",
        "line.edge.rest_time_s",
    }


def test_an_edge_never_felt_has_no_force_figures_and_no_force_bar() -> None:
    rec, path = _recording()
    columns = {name: rec.column(name) for name in rec.names}
    columns["edge_weight"] = np.ones(len(rec))
    m = edge_metrics(Recording.from_columns(columns), path)
    assert not m["edge_felt"] and math.isnan(m["force_rise_N"])
    metrics = {"line": {**_guiding_figures(), "edge": dict(m)}}
    names = [name for name, _, _, _ in check_bars("guiding", metrics)]
    assert "line.edge.force_rise_N" not in names
    assert "line.edge.configuration_flips" in names


def _guiding_figures() -> dict[str, object]:
    return {
        "path": "line",
        "max_deviation_m": 0.001,
        "max_deviation_3d_m": 0.001,
        "max_out_of_plane_m": 0.001,
        "max_lag_s": 0.3,
    }


def test_the_hand_lets_go_at_release() -> None:
    settings = OperatorSettings(path="line", speed=0.05, release_s=0.5, tremor_N=0.3)
    hand = Operator(settings, np.zeros(3), np.array([0.0, 0.0, 0.1]), dt=0.001)
    before = after = 0.0
    for k in range(1000):
        t = k * 0.001
        f = hand.force(t, np.zeros(3), np.zeros(3))
        if t < 0.5:
            before = max(before, float(np.linalg.norm(f)))
        else:
            after = max(after, float(np.linalg.norm(f)))
    assert before > 1.0  # pulling (the target runs ahead of the still tip)
    assert after == 0.0


def test_the_scenario_files_are_the_builders() -> None:
    built = edge_scenarios() + edge_scenarios(untuned=True)
    assert sorted(p.stem for p in SCENARIOS.glob("*.toml")) == sorted(s.name for s in built)
    for scenario in built:
        assert load_scenario(SCENARIOS / f"{scenario.name}.toml") == scenario
        assert dump_scenario(scenario)  # round-trips as TOML


def test_the_table_says_when_and_at_what_force_the_edge_was_felt() -> None:
    rec, path = _recording()
    metrics = {"line": {**_guiding_figures(), "edge": dict(edge_metrics(rec, path))}}
    table = format_table("guiding", metrics)
    assert "line.edge.edge_time_s" in table and "line.edge.edge_handle_force_N" in table
    assert "circle" not in table  # a one-line report lists no circle figure
