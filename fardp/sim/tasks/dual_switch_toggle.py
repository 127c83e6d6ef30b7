"""Dual switch toggle: reach the slide switch through one of four lanes and push its handle along +x
through the over-centre detent, so that it snaps into its other position. Hidden: the detent strength,
so the push needed (1.5-10 N) is known only from the wrench. The handle runs away from the tool once
over centre; a tool that backs off before that lets it fall back (lost contact), one that drives on
presses the handle into its end stop, and more than the rated force damages the switch."""
from __future__ import annotations

import mujoco
import numpy as np

from fardp.sim.tasks.base import LANE_HEIGHT, ContactTask, JointRef, TaskState, body_id
from fardp.vocabulary.tasks import SWITCH_TOGGLE

TIP_RADIUS = 0.01
THROW = 0.02  # m between the two detent positions
OVER_CENTRE = 0.1  # fraction of the half-throw around centre where the detent force reverses
STOP_AFTER_CENTRE = 0.002  # m: the toggled handle rests against its end stop this far past centre


class DualSwitchToggle(ContactTask):
    name = SWITCH_TOGGLE
    xml_name = f"{SWITCH_TOGGLE}.xml"
    correct_geoms = ("switch_handle", "switch_cap")
    wrong_geoms = ("switch_base", "switch_rail_l", "switch_rail_r")
    param_ranges = {"switch_force": (1.5, 10.0)}  # N peak detent force, just before centre
    follow_through = 0.0  # m the target keeps advancing after the give (the detent throws the handle)
    max_push_travel = 0.035

    def contact_point(self, object_pos: np.ndarray) -> np.ndarray:
        return np.array([object_pos[0] - TIP_RADIUS, object_pos[1], LANE_HEIGHT])

    def bind(self, model: mujoco.MjModel) -> None:
        self.base = body_id(model, "switch_base")
        self.joint = JointRef.of(model, "switch")
        self.joint_index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "switch")

    def place(self, model, data, layout, params) -> None:
        model.body_pos[self.base] = layout.object_pos
        model.jnt_range[self.joint_index] = (-0.001, 0.5 * THROW + STOP_AFTER_CENTRE)
        data.qpos[self.joint.qadr] = 0.0

    def detent_force(self, s: float, params: dict) -> float:
        """Over-centre detent: resists more and more toward centre (peak = switch_force just before it),
        then reverses and throws the handle into the other position."""
        u = (s - 0.5 * THROW) / (0.5 * THROW)  # -1 at the start position, +1 at the toggled one
        f = params["switch_force"]
        a = abs(u)
        if a <= OVER_CENTRE:
            return f * u / OVER_CENTRE
        side = float(np.sign(u))
        if a <= 1.0:
            return side * f * (1.0 - a) / (1.0 - OVER_CENTRE)
        return -side * f * 10.0 * (a - 1.0)  # beyond a rest position: pushed back into it

    def apply_forces(self, data, params) -> None:
        data.qfrc_applied[self.joint.dadr] = self.detent_force(float(data.qpos[self.joint.qadr]), params)

    def state(self, data, params) -> TaskState:
        s = float(data.qpos[self.joint.qadr])
        u = (s - 0.5 * THROW) / (0.5 * THROW)
        return TaskState(q=s, event=u > 0.2, final_ok=u > 0.2)  # past centre it stays: the detent holds it

    def lowdim(self, data) -> np.ndarray:
        return np.concatenate([data.xpos[self.base], [data.qpos[self.joint.qadr]]])

    def actuation_force(self, params: dict) -> float:
        return params["switch_force"]


TASK = DualSwitchToggle()
