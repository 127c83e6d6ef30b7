"""Dual button press: reach the button through one of four lanes and press it along its axis until it
clicks. Hidden: spring stiffness and actuation travel, so the press force needed (1.2-10 N) and how far
the impedance-controlled tool must be driven are known only from the wrench. Pressing on past the click
drives the cap into its hard stop; more than the rated force (actuation force + margin) damages it."""
from __future__ import annotations

import mujoco
import numpy as np

from fardp.sim.tasks.base import LANE_HEIGHT, ContactTask, JointRef, TaskState, body_id
from fardp.vocabulary.tasks import BUTTON_PRESS

TIP_RADIUS = 0.01
PRELOAD = 0.002  # m of spring preload at rest: the cap sits firmly on its lower stop
SNAP_RATIO = 0.3  # spring force multiplier past the click (the snap dome collapses)
POST_CLICK_TRAVEL = 0.0025  # m from the click to the hard stop


class DualButtonPress(ContactTask):
    name = BUTTON_PRESS
    xml_name = f"{BUTTON_PRESS}.xml"
    correct_geoms = ("button_cap",)
    wrong_geoms = ("button_panel", "button_bezel")
    param_ranges = {"button_stiffness": (400.0, 1200.0), "button_threshold": (0.003, 0.007)}
    follow_through = 0.0  # m the target keeps advancing after the give (the snap needs no help)
    max_push_travel = 0.03  # m of tool travel after first contact at which the demonstrator gives up

    def contact_point(self, object_pos: np.ndarray) -> np.ndarray:
        return np.array([object_pos[0] - TIP_RADIUS, object_pos[1], LANE_HEIGHT])

    def bind(self, model: mujoco.MjModel) -> None:
        self.panel = body_id(model, "button_panel")
        self.joint = JointRef.of(model, "button")
        self.joint_index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "button")

    def place(self, model, data, layout, params) -> None:
        model.body_pos[self.panel] = layout.object_pos
        model.jnt_range[self.joint_index] = (0.0, params["button_threshold"] + POST_CLICK_TRAVEL)
        data.qpos[self.joint.qadr] = 0.0

    def spring_force(self, q: float, params: dict) -> float:
        f = params["button_stiffness"] * (q + PRELOAD)
        return f * SNAP_RATIO if q >= params["button_threshold"] else f

    def apply_forces(self, data, params) -> None:
        data.qfrc_applied[self.joint.dadr] = -self.spring_force(float(data.qpos[self.joint.qadr]), params)

    def state(self, data, params) -> TaskState:
        q = float(data.qpos[self.joint.qadr])
        clicked = q >= params["button_threshold"]
        return TaskState(q=q, event=clicked, final_ok=True)  # a momentary button: the click is the result

    def lowdim(self, data) -> np.ndarray:
        return np.concatenate([data.xpos[self.panel], [data.qpos[self.joint.qadr]]])

    def actuation_force(self, params: dict) -> float:
        return params["button_stiffness"] * (params["button_threshold"] + PRELOAD)


TASK = DualButtonPress()
