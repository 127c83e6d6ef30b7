"""Dual box flip: reach the box through one of four lanes and push its back face along +x so that it
pivots about its front edge (held by the fixture's stopper), tips over its balance point and comes to
rest leaning on the fixture. Hidden: mass (the push needed, 1-10 N), centre-of-mass offset (how far it
must be tipped before it goes over by itself) and friction. Only the wrench tells when the box is past
balance: the push force fades to nothing there. Backing off earlier lets it fall back (lost contact);
crushing it against the fixture beyond its rated force damages it."""
from __future__ import annotations

import mujoco
import numpy as np

from fardp.sim.tasks.base import ContactTask, JointRef, TaskState, body_id, geom_id

TIP_RADIUS = 0.01
BOX_X = 0.05  # m depth along x (pivot edge to back face)
BOX_Z = 0.07  # m height
# m where the tool pushes the back face: high, so that friction on the rising face cannot lock the
# pivot (pushing at height z on a box of depth x locks for friction mu > z/x)
PUSH_HEIGHT = 0.05
FLIPPED = 1.0  # rad past which the box counts as flipped (it leans on the fixture at 1.15)


class DualBoxFlip(ContactTask):
    name = "dual_box_flip"
    xml_name = "dual_box_flip.xml"
    correct_geoms = ("box",)
    wrong_geoms = ("box_stopper",)
    param_ranges = {"box_mass": (0.4, 1.4), "box_com_offset": (-0.01, 0.01), "box_friction": (0.05, 0.25)}
    # the push force fades gradually toward the balance point: wait until it has all but vanished
    give_ratio = 0.15
    detect_lag_drop = False
    follow_through = 0.006
    # travel criterion: the box tips over its balance point within 17-29 mm of tool travel and would be
    # touched again, leaning on the fixture, at ~38 mm
    max_push_travel = 0.032

    def contact_point(self, object_pos: np.ndarray) -> np.ndarray:
        return np.array([object_pos[0] - BOX_X - TIP_RADIUS, object_pos[1], PUSH_HEIGHT])

    def bind(self, model: mujoco.MjModel) -> None:
        self.fixture = body_id(model, "box_fixture")
        self.box = body_id(model, "box")
        self.box_geom = geom_id(model, "box")
        self.joint = JointRef.of(model, "box")

    def com_x(self, params: dict) -> float:
        return -0.5 * BOX_X + params["box_com_offset"]  # body frame: pivot at 0, box toward -x

    def place(self, model, data, layout, params) -> None:
        model.body_pos[self.fixture] = layout.object_pos
        m = params["box_mass"]
        model.body_mass[self.box] = m
        model.body_ipos[self.box] = (self.com_x(params), 0.0, 0.5 * BOX_Z)
        d = 0.07  # m box width along y
        model.body_inertia[self.box] = (m / 12 * (d * d + BOX_Z**2), m / 12 * (BOX_X**2 + BOX_Z**2), m / 12 * (BOX_X**2 + d * d))
        model.geom_friction[self.box_geom, 0] = params["box_friction"]
        data.qpos[self.joint.qadr] = 0.0

    def state(self, data, params) -> TaskState:
        q = float(data.qpos[self.joint.qadr])
        return TaskState(q=q, event=q > FLIPPED, final_ok=q > FLIPPED)

    def balance_angle(self, params: dict) -> float:
        return float(np.arctan2(-self.com_x(params), 0.5 * BOX_Z))

    def lowdim(self, data) -> np.ndarray:
        return np.concatenate([data.xpos[self.fixture], [data.qpos[self.joint.qadr]]])

    def actuation_force(self, params: dict) -> float:
        """Contact force at which the box starts to pivot: the push torque must beat gravity and the
        friction the rising back face drags along the tool tip."""
        mu = params["box_friction"]
        fx = params["box_mass"] * 9.81 * (-self.com_x(params)) / (PUSH_HEIGHT - mu * BOX_X)
        return float(fx * np.hypot(1.0, mu))


TASK = DualBoxFlip()
