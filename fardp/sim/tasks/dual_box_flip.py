"""Dual box flip: reach the box through one of four lanes and push its back face along +x so that it
pivots about its front edge (held by the fixture's stopper) and tips up against the fixture's backstop,
then hold it there. Hidden: mass and centre-of-mass offset (together: the push that holds the box up,
1.3-7.5 N) and friction. Only the wrench tells how hard to hold it: too little and the box sinks back off
the backstop (lost contact); more than it needs and the excess loads the backstop, which gives way
beyond 2.5 N. The box counts as flipped once it has been held against the backstop for ``HOLD_UP_S``."""
from __future__ import annotations

import mujoco
import numpy as np

from fardp.sim.tasks.base import ContactTask, JointRef, TaskState, body_id, geom_id
from fardp.vocabulary.tasks import BOX_FLIP

TIP_RADIUS = 0.01
BOX_X = 0.08  # m depth along x (pivot edge to back face)
BOX_Z = 0.06  # m height
# m where the tool pushes the back face: high, so that friction on the rising face cannot lock the
# pivot (pushing at height z on a box of depth x locks for friction mu > z/x)
PUSH_HEIGHT = 0.05
UP_ANGLE = 0.26  # rad: the box leans on the backstop (the hinge's upper limit); it never balances there
UP_TOLERANCE = 0.015  # rad short of the backstop that still counts as against it
HOLD_UP_S = 0.5  # s the box must be held against the backstop
BACKSTOP_LIMIT = 2.5  # N (at the push point) the backstop takes before it gives way


class DualBoxFlip(ContactTask):
    name = BOX_FLIP
    xml_name = f"{BOX_FLIP}.xml"
    correct_geoms = ("box",)
    wrong_geoms = ("box_stopper",)
    param_ranges = {"box_mass": (0.2, 0.6), "box_com_offset": (-0.01, 0.01), "box_friction": (0.05, 0.15)}
    object_x = 0.09  # the pivot edge: the back face, where the tool pushes, is then at the usual 0.01
    # demonstrator: push until the box stalls against the backstop (the tool stops following the
    # target), then hold it with the force it needed just before; the travel limit is a safety stop
    contact_mode = "stall"
    hold_s = HOLD_UP_S + 0.1
    max_push_travel = 0.025

    def contact_point(self, object_pos: np.ndarray) -> np.ndarray:
        return np.array([object_pos[0] - BOX_X - TIP_RADIUS, object_pos[1], PUSH_HEIGHT])

    def bind(self, model: mujoco.MjModel) -> None:
        self.fixture = body_id(model, "box_fixture")
        self.box = body_id(model, "box")
        self.box_geom = geom_id(model, "box")
        self.joint = JointRef.of(model, "box")
        self.joint_index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "box")

    def com_x(self, params: dict) -> float:
        return -0.5 * BOX_X + params["box_com_offset"]  # body frame: pivot at 0, box toward -x

    def place(self, model, data, layout, params) -> None:
        model.body_pos[self.fixture] = layout.object_pos
        model.body_mass[self.box] = params["box_mass"]
        # body_ipos stays at the geometric centre: MuJoCo's collision bounding volumes are stored in the
        # inertial frame, so moving it at run time loses contacts. The offset centre of mass is applied
        # as the extra gravity torque it causes (apply_forces).
        model.geom_friction[self.box_geom, 0] = params["box_friction"]
        data.qpos[self.joint.qadr] = 0.0
        self._up_since = None
        self._held = False

    def apply_forces(self, data, params) -> None:
        # gravity torque about the pivot of shifting the mass by com_offset along the box's own x axis
        q = float(data.qpos[self.joint.qadr])
        data.qfrc_applied[self.joint.dadr] = params["box_mass"] * 9.81 * params["box_com_offset"] * np.cos(q)

    def state(self, data, params) -> TaskState:
        q = float(data.qpos[self.joint.qadr])
        if q >= UP_ANGLE - UP_TOLERANCE:
            if self._up_since is None:
                self._up_since = float(data.time)
            if data.time - self._up_since >= HOLD_UP_S:
                self._held = True
        else:
            self._up_since = None
        return TaskState(q=q, event=self._held, final_ok=self._held)

    def load(self, data, contact_force: float) -> float:
        """What may break: the backstop's reaction (the hinge's upper-limit torque) as a force at the push point."""
        if float(data.qpos[self.joint.qadr]) < 0.5 * UP_ANGLE:
            return 0.0  # on the table side of the hinge range: nothing pushes on the backstop
        torque = 0.0
        for i in range(data.nefc):
            if data.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT and data.efc_id[i] == self.joint_index:
                torque += abs(float(data.efc_force[i]))
        return torque / PUSH_HEIGHT

    def force_limit(self, params: dict, state: TaskState | None = None) -> float:
        return BACKSTOP_LIMIT

    def lowdim(self, data) -> np.ndarray:
        return np.concatenate([data.xpos[self.fixture], [data.qpos[self.joint.qadr]]])

    def actuation_force(self, params: dict) -> float:
        """Push (N, along +x) that holds the box against the backstop (friction neglected)."""
        a, c = -self.com_x(params), 0.5 * BOX_Z
        torque = params["box_mass"] * 9.81 * (a * np.cos(UP_ANGLE) - c * np.sin(UP_ANGLE))
        arm = (PUSH_HEIGHT - BOX_X * np.sin(UP_ANGLE)) / np.cos(UP_ANGLE)  # along the tilted back face
        return float(torque / arm * np.cos(UP_ANGLE))


TASK = DualBoxFlip()
