"""ur_bridge's settings and its ur_rtde boundary without ur_rtde installed."""

from __future__ import annotations

import importlib.util

import pytest
from comanip.services.ur_bridge.__main__ import UrBridgeSettings
from comanip.services.ur_bridge.rtde import RobotUnavailableError, UrRtdeInterface
from pydantic import ValidationError


def test_the_real_backend_needs_an_explicit_host() -> None:
    with pytest.raises(ValidationError, match="host"):
        UrBridgeSettings()
    assert UrBridgeSettings(backend="fake").host is None


def test_defaults_are_the_designs_safe_defaults() -> None:
    settings = UrBridgeSettings(host="192.168.10.2")
    assert settings.host == "192.168.10.2"
    assert settings.backend == "rtde"
    assert settings.rate_hz == 500.0  # robot_rate_hz None: an e-Series
    assert settings.watchdog_hz == 50.0
    assert settings.command_timeout_periods == 3.0
    assert (settings.max_joint_speed, settings.acceleration) == (1.0, 2.0)
    config = settings.bridge_config()
    assert config.period == pytest.approx(0.002)
    assert config.command_timeout == pytest.approx(0.006)
    assert UrBridgeSettings(host="h", robot_rate_hz=125.0).bridge_config().period == pytest.approx(
        0.008
    )
    # Commands silent for 0.1 s latch command_lost; never before the 3-period stop.
    assert settings.command_loss().fault_after == pytest.approx(0.1)
    slow = UrBridgeSettings(host="h", robot_rate_hz=125.0, command_timeout_periods=20.0)
    assert slow.command_loss().fault_after == pytest.approx(0.16)
    assert settings.watch == ()


def test_environment_overrides(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COMANIP_UR_BRIDGE_HOST", "10.0.0.7")
    monkeypatch.setenv("COMANIP_UR_BRIDGE_MAX_JOINT_SPEED", "0.5")
    settings = UrBridgeSettings()
    assert settings.host == "10.0.0.7"
    assert settings.max_joint_speed == 0.5


@pytest.mark.parametrize(
    ("values", "field"),
    [
        ({"mode": "lockstep"}, "realtime"),
        ({"watchdog_hz": 20.0}, "watchdog_hz"),
        ({"robot_rate_hz": 125.0, "watchdog_hz": 100.0}, "watchdog_hz"),
        ({"max_joint_speed": 4.0}, "max_joint_speed"),
        ({"acceleration": 0.0}, "acceleration"),
        ({"stop_deceleration": 50.0}, "stop_deceleration"),
        ({"backend": "ursim"}, "backend"),
        ({"reconnect_interval_s": 0.0}, "reconnect_interval_s"),
        ({"speed": 1.0}, "speed"),
        ({"watch": ("controller", "planner")}, "watch"),
        ({"watch": ("sim",)}, "watch"),
        ({"command_loss_fault_s": 0.0}, "command_loss_fault_s"),
    ],
)
def test_bad_settings_are_rejected(values: dict[str, object], field: str) -> None:
    with pytest.raises(ValidationError, match=field):
        UrBridgeSettings(**{"host": "192.168.10.2", **values})  # type: ignore[arg-type]


@pytest.mark.skipif(
    importlib.util.find_spec("rtde_control") is not None, reason="ur_rtde is installed here"
)
def test_rtde_backend_without_ur_rtde_says_how_to_install_it() -> None:
    with pytest.raises(RobotUnavailableError, match=r"pip install 'comanip\[real\]'"):
        UrRtdeInterface("127.0.0.1", 500.0)
