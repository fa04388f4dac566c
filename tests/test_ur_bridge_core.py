"""ur_bridge's pure logic: what it sends each period, from the command, its age and the robot."""

from __future__ import annotations

import numpy as np
import pytest
from comanip.services.ur_bridge.core import (
    STOP_LEAD_S,
    Action,
    BridgeConfig,
    BridgeLogic,
    CommandLossWatch,
    Decision,
    Reason,
    RobotReading,
)

from comanip.errors import ParameterError
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand

PERIOD = 0.002
"""An e-Series period [s]."""

HOME = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)


def _reading(**change: object) -> RobotReading:
    values: dict[str, object] = dict(
        q=HOME,
        qd=(0.0,) * 6,
        tcp_pose=None,
        tcp_force=None,
        robot_mode=RobotMode.RUNNING,
        safety_mode=SafetyMode.NORMAL,
    )
    values.update(change)
    return RobotReading(**values)  # type: ignore[arg-type]


def _command(qd: object, state_stamp: float, seq: int = 0) -> JointVelocityCommand:
    return JointVelocityCommand(
        stamp=state_stamp, seq=seq, qd=qd, state_stamp=state_stamp, state_seq=seq
    )


class Driver:
    """Steps a BridgeLogic one period at a time on a simulated clock; the controller answers
    the previous period's state at once (receive time = the period's start)."""

    def __init__(self, **config: float) -> None:
        self.logic = BridgeLogic(BridgeConfig(period=PERIOD, **config))
        self.k = 0

    @property
    def now(self) -> float:
        return self.stamp(self.k)

    @staticmethod
    def stamp(k: int) -> float:
        """The stamp of period k's state (the same float each time it is computed)."""
        return 10.0 + k * PERIOD

    def step(
        self,
        qd: object | None = (0.1, 0.0, 0.0, 0.0, 0.0, 0.0),
        *,
        answers: float | None = None,
        age_periods: float = 0.0,
        reading: RobotReading | None = None,
        connected: bool = True,
        watchdog_armed: bool = True,
        fault: str | None = None,
    ) -> Decision:
        self.k += 1
        now = self.now
        command = None
        if qd is not None:
            stamp = answers if answers is not None else self.stamp(self.k - 1)
            command = _command(qd, stamp, self.k)
        robot = (reading or _reading()) if connected else None
        return self.logic.update(
            robot,
            now,
            command,
            now - age_periods * PERIOD,
            now,
            watchdog_armed=watchdog_armed,
            fault=fault,
        )


def test_clamping_keeps_direction_and_limits_speed_and_acceleration() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        driver = Driver(max_joint_speed=1.0, acceleration=2.0)
        driver.step()  # first period: the recovery stamp is set, the answer is older
        desired = rng.uniform(-3.0, 3.0, 6)
        direction = desired / np.linalg.norm(desired)
        previous = np.zeros(6)
        for _ in range(300):  # 1 rad/s at 2 rad/s² takes 250 periods
            decision = driver.step(tuple(desired))
            assert decision.action == Action.SPEEDJ
            qd = np.array(decision.qd)
            np.testing.assert_allclose(qd / np.linalg.norm(qd), direction, atol=1e-12)
            assert np.max(np.abs(qd - previous)) <= 2.0 * PERIOD + 1e-12
            assert np.max(np.abs(qd)) <= 1.0 + 1e-12
            previous = qd
        np.testing.assert_allclose(qd, desired / np.max(np.abs(desired)), atol=1e-12)


def test_a_command_within_limits_is_sent_unchanged_once_reached() -> None:
    driver = Driver()
    driver.step()
    small = (0.002, -0.001, 0.0, 0.0, 0.003, 0.0)
    decision = driver.step(small)
    assert decision.action == Action.SPEEDJ
    assert decision.qd == pytest.approx(small, abs=1e-15)


@pytest.mark.parametrize(
    ("reading", "reason"),
    [
        (_reading(safety_mode=SafetyMode.PROTECTIVE_STOP), Reason.PROTECTIVE_STOP),
        (_reading(protective_stopped=True), Reason.PROTECTIVE_STOP),
        (_reading(emergency_stopped=True), Reason.EMERGENCY_STOP),
        (_reading(safety_mode=SafetyMode.ROBOT_EMERGENCY_STOP), Reason.NOT_RUNNING),
        (_reading(robot_mode=RobotMode.IDLE), Reason.NOT_RUNNING),
        (_reading(robot_mode=RobotMode.POWER_OFF), Reason.NOT_RUNNING),
        (_reading(safety_mode=SafetyMode.SAFEGUARD_STOP), Reason.NOT_RUNNING),
    ],
)
def test_no_speedj_while_the_robot_cannot_move(reading: RobotReading, reason: Reason) -> None:
    driver = Driver()
    driver.step()
    assert driver.step().action == Action.SPEEDJ
    decision = driver.step(reading=reading)
    assert decision.action == Action.STOP
    assert decision.reason == reason
    assert decision.qd == (0.0,) * 6
    for _ in range(20):  # fresh commands keep coming: the arm stays still, stopped once
        decision = driver.step(reading=reading)
        assert decision.action == Action.HOLD
        assert decision.reason == reason


def test_no_speedj_while_not_connected_or_the_watchdog_is_not_armed() -> None:
    driver = Driver()
    driver.step()
    assert driver.step().action == Action.SPEEDJ
    assert driver.step(connected=False).action == Action.STOP
    assert driver.step(connected=False).reason == Reason.NOT_CONNECTED
    assert driver.step(watchdog_armed=False).reason == Reason.WATCHDOG_NOT_ARMED
    assert driver.step(watchdog_armed=False).action == Action.HOLD


def test_reduced_mode_moves() -> None:
    driver = Driver()
    driver.step()
    assert driver.step(reading=_reading(safety_mode=SafetyMode.REDUCED)).action == Action.SPEEDJ


def test_a_stale_command_stops_once_just_before_three_periods() -> None:
    """At 3 periods less the 1 ms stop lead (speedStop then reaches the arm within 3 periods
    of the command's publication)."""
    driver = Driver(command_timeout_periods=3.0)
    limit = (3.0 * PERIOD - STOP_LEAD_S) / PERIOD
    driver.step()
    assert driver.step().action == Action.SPEEDJ
    assert driver.step(age_periods=limit - 0.01).action == Action.SPEEDJ
    decision = driver.step(age_periods=limit + 0.01)
    assert decision.action == Action.STOP
    assert decision.reason == Reason.COMMAND_STALE
    assert any("stale" in event for event in decision.events)
    assert driver.step(age_periods=4.0).action == Action.HOLD
    assert driver.step(qd=None).action == Action.HOLD


def test_a_command_answering_a_state_older_than_the_timeout_stops_whenever_it_arrives() -> None:
    """Rule 2 by stamp: held up between the PCs, it arrives fresh but answers an old state."""
    driver = Driver()
    for _ in range(6):
        driver.step()
    assert driver.step().action == Action.SPEEDJ
    late = driver.stamp(driver.k - 3)  # 4 periods before the state published now
    decision = driver.step(answers=late)
    assert (decision.action, decision.reason) == (Action.STOP, Reason.COMMAND_STALE)
    assert any("periods old" in event for event in decision.events)
    assert driver.step(answers=driver.stamp(driver.k - 3)).action == Action.HOLD
    assert driver.step().action == Action.SPEEDJ  # an answer to a recent state


def test_no_command_yet_holds() -> None:
    driver = Driver()
    for _ in range(3):
        decision = driver.step(qd=None)
        assert decision.action == Action.HOLD
        assert decision.reason == Reason.NO_COMMAND


def test_at_start_only_commands_answering_the_bridges_states_move() -> None:
    driver = Driver()
    first = driver.step(answers=1.0)  # a command from an earlier run of the stack
    assert first.reason == Reason.AWAITING_FRESH_COMMAND
    assert driver.logic.recovery_stamp == driver.now
    assert driver.step(answers=driver.logic.recovery_stamp - 1e-6).action == Action.HOLD
    assert driver.step(answers=driver.logic.recovery_stamp).action == Action.SPEEDJ


@pytest.mark.parametrize(
    "stop_with",
    [
        {"reading": _reading(safety_mode=SafetyMode.PROTECTIVE_STOP)},
        {"connected": False},
        {"age_periods": 5.0},
        {"watchdog_armed": False},
        {"fault": "controller:input_lost_tool"},
    ],
    ids=["protective_stop", "lost_connection", "stale", "watchdog", "fault"],
)
def test_recovery_needs_commands_answering_a_state_published_after_it(
    stop_with: dict[str, object],
) -> None:
    driver = Driver()
    driver.step()
    assert driver.step().action == Action.SPEEDJ
    before_stop = driver.now
    assert driver.step(**stop_with).action == Action.STOP  # type: ignore[arg-type]
    stop_k = driver.k
    for _ in range(3):
        driver.step(**stop_with)  # type: ignore[arg-type]
    # The robot can move again; the first state published now is the recovery stamp. A stale
    # command does not stop the robot: its recovery is the first state after the stop.
    decision = driver.step(answers=before_stop)
    recovery = driver.logic.recovery_stamp
    stale = "age_periods" in stop_with
    assert recovery == (driver.stamp(stop_k + 1) if stale else driver.now)
    assert decision.action == Action.HOLD
    assert decision.reason == Reason.AWAITING_FRESH_COMMAND
    # Fresh by receive time, but answering states from before the recovery: no motion.
    for answers in (before_stop, recovery - PERIOD, recovery - 1e-9):
        assert driver.step(answers=answers).action == Action.HOLD
    # A command answering a state since the recovery (the newest; one that old is by now
    # stale by its stamp, rule 2) moves the arm.
    assert driver.step().action == Action.SPEEDJ
    # and it ramps from zero again, not from the speed before the stop
    assert driver.logic.qd_sent[0] == pytest.approx(min(0.1, 2.0 * PERIOD))


def test_safety_mode_changes_are_reported_and_published() -> None:
    driver = Driver()
    driver.step()
    stopped = driver.step(reading=_reading(safety_mode=SafetyMode.PROTECTIVE_STOP))
    assert any("NORMAL -> PROTECTIVE_STOP" in event for event in stopped.events)
    assert any("protective_stop" in event for event in stopped.events)
    again = driver.step()
    assert any("PROTECTIVE_STOP -> NORMAL" in event for event in again.events)
    assert any("can move again" in event for event in again.events)


def test_a_stop_flag_is_never_published_as_a_movable_mode() -> None:
    state = _reading(protective_stopped=True).to_state(1.0, 0, PERIOD)
    assert state.safety_mode == SafetyMode.PROTECTIVE_STOP
    assert not state.can_move
    state = _reading(emergency_stopped=True).to_state(1.0, 0, PERIOD)
    assert not state.can_move
    state = _reading(safety_mode=SafetyMode.REDUCED).to_state(1.0, 0, PERIOD)
    assert state.safety_mode == SafetyMode.REDUCED
    assert state.can_move


@pytest.mark.parametrize("name", ["period", "command_timeout_periods", "max_joint_speed"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_config_is_rejected(name: str, value: float) -> None:
    values = {"period": PERIOD, name: value}
    with pytest.raises(ParameterError, match=name):
        BridgeConfig(**values)


def test_a_latched_fault_stops_and_holds_with_its_reason() -> None:
    driver = Driver()
    driver.step()
    assert driver.step().action == Action.SPEEDJ
    decision = driver.step(fault="command_lost")
    assert (decision.action, decision.reason) == (Action.STOP, Reason.FAULT_LATCHED)
    assert any("command_lost" in event for event in decision.events)
    assert driver.step(fault="command_lost").action == Action.HOLD
    # A robot that cannot move is the stronger reason, reported first.
    stopped = _reading(safety_mode=SafetyMode.PROTECTIVE_STOP)
    assert driver.step(fault="command_lost", reading=stopped).reason == Reason.PROTECTIVE_STOP


def test_commands_are_lost_only_while_states_are_published() -> None:
    watch = CommandLossWatch(0.1)
    assert not watch.update(True, False, float("-inf"), 0.0)  # nothing received yet
    assert watch.age is None
    assert not watch.update(True, True, 0.0, 0.1)  # exactly the limit: not yet
    assert watch.update(True, True, 0.0, 0.1 + 1e-9)
    assert watch.age == pytest.approx(0.1)
    # The robot link drops: no state, no command due; back, the age counts from then.
    assert not watch.update(False, True, 0.0, 5.0)
    assert not watch.update(True, True, 0.0, 6.0)
    assert watch.age == 0.0
    assert not watch.update(True, True, 0.0, 6.1)
    assert watch.update(True, True, 0.0, 6.2)
    assert not watch.update(True, True, 6.15, 6.2)  # a command came: flowing again
    assert watch.age == pytest.approx(0.05)


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_command_loss_needs_a_finite_positive_limit(value: float) -> None:
    with pytest.raises(ParameterError, match="fault_after"):
        CommandLossWatch(value)
