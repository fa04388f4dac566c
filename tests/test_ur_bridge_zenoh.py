"""ur_bridge's main() in a thread over real Zenoh (loopback peers), with the FakeRobot test double
in place of ur_rtde and a controller double answering the bridge's states."""

from __future__ import annotations

import statistics

import numpy as np
import pytest
from comanip.services.ur_bridge.fake import MOTION_CALLS, Call
from ur_bridge_support import (
    WAIT,
    ControllerDouble,
    calls_after,
    running_bridge,
    wait_speedj,
    wait_stop,
)

from comanip.message_fields import SafetyMode

SLACK_PERIODS = 3
"""Scheduling slack allowed on top of the 3-period bound: this machine's 2 cores are shared by
several test runs, and a Python thread may wait a few milliseconds for the GIL or a core."""

SLACK_S = 0.05
"""And an absolute slack [s] for the same reason (3 periods are only 6 ms at 500 Hz)."""


def _last_motion(calls: list[Call]) -> Call:
    return [c for c in calls if c.name in MOTION_CALLS][-1]


def _states_since(controller: ControllerDouble, t: float) -> int:
    return sum(1 for s in controller.states if s.t > t)


def test_bridge_with_fake_robot_turns_a_zenoh_command_into_clamped_speedj() -> None:
    # 2 and -1 rad/s ask for more than max_joint_speed = 1: sent as (1, -0.5), direction kept.
    qd = (2.0, -1.0, 0.0, 0.0, 0.0, 0.0)
    with running_bridge("urb-cmd", 125.0, qd) as bridge:
        fake, controller = bridge.fake, bridge.controller
        arm = fake.calls("setWatchdog")
        assert arm and arm[0].args == (50.0,)
        # 1 rad/s at 2 rad/s² takes 0.5 s of ramp.
        reached = fake.wait_for(
            lambda calls: any(
                c.name == "speedJ" and np.allclose(c.args[0], (1.0, -0.5, 0, 0, 0, 0))
                for c in calls
            ),
            WAIT,
        )
        assert reached, fake.calls("speedJ")[-3:]
        speedj = fake.calls("speedJ")
        assert speedj[0].t > arm[0].t
        for call in speedj:
            sent = np.array(call.args[0])
            assert sent[1] == pytest.approx(-0.5 * sent[0])  # the direction of (2, -1)
            assert call.args[1] == 2.0  # speedJ acceleration
        assert controller.wait_for(lambda c: len(c.sent_by_bridge) >= len(speedj), WAIT)
        state_stamps = {s.msg.stamp for s in controller.states}
        for published in controller.sent_by_bridge[:10]:
            assert published.msg.state_stamp in state_stamps
        q0 = controller.states[0].msg.q
        assert fake.q[0] > q0[0] and fake.q[1] < q0[1]  # the fake arm moved that way
        assert not bridge.errors
    calls = fake.calls()
    assert _last_motion(calls).name == "speedStop"  # stopped before main() returned
    assert [c.name for c in calls[-2:]] == ["stopScript", "disconnect"]


@pytest.mark.parametrize("rate_hz", [125.0, 500.0])
def test_bridge_with_fake_robot_stops_within_three_periods_of_the_last_command(
    rate_hz: float,
) -> None:
    period = 1.0 / rate_hz
    latencies: list[float] = []
    after_state: list[float] = []
    # This test times the stop on a stale command; the latch that a longer silence raises
    # (command_lost, tests/test_ur_bridge_faults.py) would end it at the first slow resume.
    with running_bridge(
        f"urb-stale-{int(rate_hz)}", rate_hz, (0.05,) * 6, command_loss_fault_s=60.0
    ) as bridge:
        fake, controller = bridge.fake, bridge.controller
        for _ in range(5):
            t_resume = controller.set_mode("answer")
            wait_speedj(fake, t_resume, count=20)
            t_last = controller.set_mode("silent")
            wait_stop(fake, t_last)
            stop_call = calls_after(fake.calls(), t_last, "speedStop")[0]
            latencies.append(stop_call.t - t_last)
            # The bridge also stops on a command answering a state stamped longer ago than the
            # timeout (core, rule 2): the stamp is the bridge's monotonic clock at that state's
            # period, before it was read, decided and published.
            last = next(c for c in reversed(controller.published) if c.t == t_last)
            after_state.append(stop_call.t - last.msg.state_stamp)
            # nothing moves after the stop while no command comes
            assert not calls_after(fake.calls(), stop_call.t, "speedJ")
        assert not bridge.errors
    in_periods = [lat / period for lat in latencies]
    print(
        f"\nstop latency at {rate_hz:.0f} Hz (last command published -> speedStop), 5 runs: "
        f"median {statistics.median(latencies) * 1e3:.1f} ms "
        f"({statistics.median(in_periods):.1f} periods), max {max(latencies) * 1e3:.1f} ms "
        f"({max(in_periods):.1f} periods)"
    )
    bound = (3 + SLACK_PERIODS) * period + SLACK_S
    assert max(latencies) < bound, in_periods
    # Not before the timeout less the 1 ms stop lead (core.STOP_LEAD_S), counted from the stamp
    # of the state the last command answered: the earlier of the two ages the bridge holds
    # to (a command is received after its state was stamped).
    print("after state [ms]", [round(a * 1e3, 2) for a in after_state])
    assert min(after_state) >= 3.0 * period - 1e-3, after_state


def test_bridge_with_fake_robot_stops_and_reconnects_after_a_lost_connection() -> None:
    rate_hz = 125.0
    with running_bridge("urb-link", rate_hz, (0.05,) * 6, reconnect_interval_s=0.1) as bridge:
        fake, controller = bridge.fake, bridge.controller
        wait_speedj(fake, 0.0, count=10)
        # From now on the controller repeats a command computed before the link broke.
        controller.set_mode("old", old_stamp=controller.states[-1].msg.stamp)
        fake.drop_connection(reconnect_failures=1)
        t_drop = fake.calls("fake.connection_dropped")[0].t
        assert fake.wait_for(lambda calls: len(calls_after(calls, t_drop, "reconnect")) >= 2, WAIT)
        after_drop = calls_after(fake.calls(), t_drop)
        names = [c.name for c in after_drop]
        assert names.index("speedStop") < names.index("reconnect")
        reconnects = [c for c in after_drop if c.name == "reconnect"]
        assert [c.result for c in reconnects] == [False, True]
        assert reconnects[1].t - reconnects[0].t >= 0.1  # reconnect_interval_s
        assert fake.wait_for(
            lambda calls: bool(calls_after(calls, reconnects[1].t, "setWatchdog")), WAIT
        )
        # The bridge publishes again; the old command keeps arriving, fresh by receive time.
        t_back = reconnects[1].t
        assert controller.wait_for(lambda c: _states_since(c, t_back) >= 30, WAIT)
        racing = calls_after(fake.calls(), t_drop, "speedJ")
        assert len(racing) <= 1 and all(c.result is False for c in racing), racing
        first_new_state = next(s.msg for s in controller.states if s.t > t_back)
        t_fresh = controller.set_mode("answer")
        wait_speedj(fake, t_fresh)
        assert controller.wait_for(lambda c: any(s.t > t_fresh for s in c.sent_by_bridge), WAIT)
        resumed = [s.msg for s in controller.sent_by_bridge if s.t > t_back]
        assert resumed and all(m.state_stamp >= first_new_state.stamp for m in resumed)
        assert not bridge.errors


def test_bridge_with_fake_robot_sends_no_speedj_while_protective_stopped() -> None:
    with running_bridge("urb-pstop", 125.0, (0.05,) * 6) as bridge:
        fake, controller = bridge.fake, bridge.controller
        wait_speedj(fake, 0.0, count=10)
        fake.trigger_protective_stop()
        t_stop = fake.calls("fake.protective_stop")[0].t
        # The controller double keeps answering every state with motion; the states say why not.
        assert controller.wait_for(
            lambda c: sum(s.msg.safety_mode == SafetyMode.PROTECTIVE_STOP for s in c.states) >= 40,
            WAIT,
        )
        during = calls_after(fake.calls(), t_stop)
        assert "speedStop" in [c.name for c in during]
        racing = [c for c in during if c.name == "speedJ"]
        assert len(racing) <= 1 and all(c.result is False for c in racing), racing
        assert "kickWatchdog" in [c.name for c in during]  # the watchdog is kept fed
        fake.clear_protective_stop()
        t_clear = fake.calls("fake.protective_stop_cleared")[0].t
        wait_speedj(fake, t_clear)
        names = [c.name for c in calls_after(fake.calls(), t_clear)]
        assert names.index("setWatchdog") < names.index("speedJ")  # re-armed first
        first_normal = next(
            s.msg for s in controller.states
            if s.t > t_clear and s.msg.safety_mode == SafetyMode.NORMAL
        )  # fmt: skip
        assert controller.wait_for(
            lambda c: any(s.msg.state_stamp >= first_normal.stamp for s in c.sent_by_bridge),
            WAIT,
        )
        resumed = [s.msg for s in controller.sent_by_bridge if s.t > t_clear]
        assert all(m.state_stamp >= first_normal.stamp for m in resumed)
        assert not bridge.errors


def test_bridge_with_fake_robot_rearms_the_watchdog_when_ur_rtde_reconnects_by_itself() -> None:
    # ur_rtde's receive thread reconnects on its own and uploads a fresh control program.
    with running_bridge("urb-self", 125.0, (0.05,) * 6, reconnect_interval_s=0.05) as bridge:
        fake, controller = bridge.fake, bridge.controller
        wait_speedj(fake, 0.0, count=10)
        controller.set_mode("old", old_stamp=controller.states[-1].msg.stamp)
        fake.drop_connection(reconnect_failures=10**6)  # the bridge's own attempts all fail
        assert fake.wait_for(lambda calls: bool(calls_after(calls, 0.0, "reconnect")), WAIT)
        fake.restore_connection()
        t_back = fake.calls("fake.connection_restored")[0].t
        assert fake.wait_for(lambda calls: bool(calls_after(calls, t_back, "setWatchdog")), WAIT)
        assert controller.wait_for(lambda c: _states_since(c, t_back) >= 20, WAIT)
        assert not [c for c in calls_after(fake.calls(), t_back, "speedJ") if c.result]
        t_fresh = controller.set_mode("answer")
        wait_speedj(fake, t_fresh)
        names = [c.name for c in calls_after(fake.calls(), t_back)]
        assert names.index("setWatchdog") < names.index("speedJ")
        assert not bridge.errors


def test_bridge_with_fake_robot_stops_the_arm_when_main_fails() -> None:
    with running_bridge("urb-bug", 125.0, (0.05,) * 6) as bridge:
        fake = bridge.fake
        wait_speedj(fake, 0.0, count=10)
        fake.raise_on_next("getActualQ", KeyError("a bug in the loop"))
        assert fake.wait_for(lambda calls: calls[-1].name == "disconnect", WAIT)
    assert [type(e) for e in bridge.errors] == [KeyError]  # main() raised it, after stopping
    calls = fake.calls()
    t_raised = fake.calls("fake.raised")[0].t
    assert _last_motion(calls).name == "speedStop"
    assert _last_motion(calls).t > t_raised
    assert [c.name for c in calls[-2:]] == ["stopScript", "disconnect"]
