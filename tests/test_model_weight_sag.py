"""The tool's own weight compresses its spring when it tilts (``comanip.spring.weight_sag``): the
contact point the controller and safety use (``forward(..., with_sag=True)``) is where the sim's
tip really is, for a tool at rest in free air at any tilt.

The sim's spring is preloaded to carry the weight hanging straight down (``docs/sim.md``); the
closed form of the sag is G (1 + u_z) / k_s. Tolerance: the sim settles for 1.5 s with zero
command; the spring-tool oscillator (critically damped, ω = √(k_s/m) ≈ 70 rad/s) is at rest to
far below 1 µm by then, and the arm servo holds q to ~1e-7 rad.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.sim.core import SimCore

from comanip.model import RobotModel
from comanip.scenario import Scenario
from comanip.scenario_surface import Surface
from comanip.spring import weight_sag
from comanip.tool import ToolDescription

SETTLE_TICKS = 190  # 1.5 s at 125 Hz
TIP_TOL = 1e-6  # [m], see the module docstring


@pytest.mark.parametrize("tilt_deg", [0.0, 19.0, 45.0])
@pytest.mark.parametrize("tool_mass", [0.4, 1.2])
def test_contact_point_with_weight_sag_is_the_sims_tip(tilt_deg: float, tool_mass: float) -> None:
    tool = ToolDescription.default().model_copy(update={"tool_mass": tool_mass})
    scenario = Scenario(
        tool=tool, surface=Surface(type="none"), misalignment_deg=tilt_deg, duration_s=2.0
    )
    core = SimCore(scenario)
    core.initial_output()
    for _ in range(SETTLE_TICKS):
        out = core.step_tick(np.zeros(6))
    q = np.asarray(out.state.q)
    robot = RobotModel.from_urdf(tool)
    kin = robot.forward(q, f_s=0.0, with_sag=True)
    tip_sim = np.asarray(out.truth.tip)
    np.testing.assert_allclose(kin.T_world_C2[:3, 3], tip_sim, atol=TIP_TOL, rtol=0)
    # The sag is the closed form, and without it the model is off by exactly that much.
    R = kin.T_world_S2[:3, :3]
    sag = weight_sag(tool, R)
    expected = tool.weight_N * (1.0 + R[2, 2]) / tool.spring_stiffness
    assert sag == pytest.approx(expected, rel=1e-12)
    rigid = robot.forward(q, f_s=0.0).T_world_C2[:3, 3]
    assert float(np.linalg.norm(rigid - tip_sim)) == pytest.approx(sag, abs=TIP_TOL)
    if tilt_deg > 0.0:
        assert sag > 10 * TIP_TOL, "the check would not see a missing sag"
    else:
        assert math.isclose(sag, 0.0, abs_tol=1e-9)  # q0 points down to ~1e-8 rad
