"""Collecting calibration readings from a running stack (``comanip calibrate --connect``): only
while its controller is not armed, driving the arm through the poses over the command key.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping

import zenoh

from comanip.errors import ComanipError
from comanip.keys import Keys, Service
from comanip.messages import FaultStatus

from ..progress import ProgressCallback
from ..runtime import StatusWatch, client_config
from .calibration_config import CalibrationConfig
from .pose_driver import PlanRefusedError, PoseDriver, PoseReadings
from .pose_link import DriverLink
from .poses import report_plan
from .stacks import ExperimentError

#: Fewest distinct poses with readings per sensor: three gravity directions (compensation.py).


class ControllerRunningError(ComanipError):
    """The controller is armed (or may be): calibration would fight it."""


CALIBRATE_UNARMED: str = (
    "start the stack unarmed and calibrate it before it arms: `comanip up --calibrate manual` "
    "(sim) or `comanip up --real` without --params, then this command, then `comanip reset`"
)


def _controller_alive(session: zenoh.Session, keys: Keys, timeout_s: float) -> bool:
    replies = session.liveliness().get(keys.alive(Service.CONTROLLER), timeout=timeout_s)
    return any(reply.ok is not None for reply in replies)


def _controller_unarmed(statuses: Mapping[str, FaultStatus]) -> bool | None:
    """False if the controller's newest status says armed (or says nothing of arming: a
    controller that does not know arming commands from start-up), True if it says not armed,
    None if it has not reported."""
    status = statuses.get(Service.CONTROLLER.value)
    return None if status is None else status.armed is False


def collect_connected(
    endpoint: str,
    keys: Keys,
    driver: PoseDriver,
    config: CalibrationConfig,
    timeout_s: float,
    stop: threading.Event | None = None,
    progress: ProgressCallback | None = None,
) -> PoseReadings:
    """Readings from a running stack, driving its robot in realtime (see the module docstring).

    Args:
        endpoint: The stack's router.
        keys: The robot's keys.
        driver: Follows the plan.
        config: Motion, workspace, timeouts.
        timeout_s: Longest run [s].
        stop: Set to abort (``comanip up`` stopping); None: only the timeout ends it early.
        progress: Told how far along the plan the arm is, a few times a second.

    Raises:
        ControllerRunningError: The controller is armed, or armed during the run.
        PlanRefusedError: The plan was refused before motion, or the run aborted.
        ExperimentError: No robot state arrived, the run timed out or was stopped.
    """
    conf = client_config(endpoint)
    controller_armed = threading.Event()

    def on_status(status: FaultStatus) -> None:
        if status.service == Service.CONTROLLER.value and status.armed is not False:
            controller_armed.set()
            driver.halt("the controller armed")

    try:
        session = zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ExperimentError(f"cannot reach the router at {endpoint}: {exc}") from exc
    with session, StatusWatch(session, keys, on_status) as statuses:
        if _controller_alive(session, keys, config.liveliness_timeout_s):
            statuses.wait_for(
                lambda newest: _controller_unarmed(newest) is not None,
                config.liveliness_timeout_s,
            )
            unarmed = _controller_unarmed(statuses.newest())
            if not unarmed:
                said = "says it is armed" if unarmed is False else "did not say it is unarmed"
                raise ControllerRunningError(
                    f"the controller is running and {said} ({keys.fault(Service.CONTROLLER)}): "
                    f"it commands the arm, and the two would fight. To calibrate: "
                    f"{CALIBRATE_UNARMED}."
                )
        started = time.monotonic()
        with DriverLink(session, keys, driver) as link:
            try:
                while not driver.finished.wait(0.1):  # an event wait; 0.1 s to check timeouts
                    report_plan(driver, progress, "calibration")
                    elapsed = time.monotonic() - started
                    if driver.trajectory is None and elapsed > config.state_timeout_s:
                        raise ExperimentError(
                            f"no robot state on {keys.robot_state} within "
                            f"{config.state_timeout_s} s: is ur_bridge or a realtime sim running "
                            f"behind {endpoint}?"
                        )
                    if elapsed > timeout_s:
                        raise ExperimentError(f"the calibration did not finish in {timeout_s} s")
                    if stop is not None and stop.is_set():
                        driver.halt("on request")
                report_plan(driver, progress, "calibration")  # the last line: where it ended
            finally:
                if not controller_armed.is_set():  # else the controller has the arm now
                    link.stop_motion()
    if controller_armed.is_set():
        raise ControllerRunningError("the controller armed during the calibration: stopped")
    if stop is not None and stop.is_set():
        raise ExperimentError("the calibration was stopped")
    if driver.problems or driver.aborted:
        raise PlanRefusedError(driver.problems, driver.aborted)
    return driver.readings
