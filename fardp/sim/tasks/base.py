"""What every contact task shares: the scene layout (two front blocks, a centre post, four lanes), the
per-episode randomisation, and the contract a task module fills in (its object, its hidden physical
parameters, the event that completes it).

All three tasks are approached the same way: the tool leaves the start pose, threads one of four lanes
between the obstacles, lines up with the object's contact point and pushes along +x. What differs is the
object's force response, which depends on hidden parameters that only the wrench reveals.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from fardp.sim.physics_shift import drawn_range

OBSTACLES = ("front_block_right", "center_post", "front_block_left")  # ordered by y, right (-y) first
ASSETS = Path(__file__).resolve().parent.parent / "assets"

LANE_HEIGHT = 0.05  # m, TCP height while threading the obstacles (obstacles are 0.12 m tall)
START_X = -0.30
BLOCK_ROW_X = -0.10
BLOCK_HALF_X = 0.02


@dataclass
class Layout:
    """Where things are in one episode (all visible to cameras, so a policy may know them)."""

    start: np.ndarray  # (3,) TCP start position
    obstacles: dict[str, np.ndarray]  # name -> (3,) body position
    object_pos: np.ndarray  # (3,) the task object's anchor (button face / lever hinge / box pivot)
    contact: np.ndarray  # (3,) where the tool tip centre first touches the object, approached along +x

    def lane_y(self, lane: str) -> float:
        """Centre of a lane at the obstacle row: between neighbours, or beside the outer blocks."""
        yr, yp, yl = (float(self.obstacles[n][1]) for n in OBSTACLES)
        half_r, half_p = 0.02, 0.015
        if lane == "right":
            return yr - half_r - 0.035
        if lane == "middle_right":
            return 0.5 * ((yr + half_r) + (yp - half_p))
        if lane == "middle_left":
            return 0.5 * ((yp + half_p) + (yl - half_r))
        if lane == "left":
            return yl + half_r + 0.035
        raise ValueError(f"unknown lane {lane!r}")

    def to_dict(self) -> dict:
        return {"start": self.start.tolist(), "object_pos": self.object_pos.tolist(),
                "contact": self.contact.tolist(), **{k: v.tolist() for k, v in self.obstacles.items()}}


@dataclass
class TaskState:
    """The task object's state after a physics step, as the outcome rules need it."""

    q: float  # the object's coordinate (button travel m, lever angle rad, box angle rad)
    event: bool  # the actuation happened (click / toggle past centre / tipped past balance)
    final_ok: bool  # the object is in its completed state now


class ContactTask:
    """Base class; subclasses set the class attributes and implement the object-specific methods."""

    name: str = ""
    xml_name: str = ""
    correct_geoms: tuple[str, ...] = ()  # touching these is contact at the right place
    wrong_geoms: tuple[str, ...] = ()  # touching these is contact at the wrong place
    param_ranges: dict[str, tuple[float, float]] = {}
    object_x: float = 0.05  # m nominal x of the object's anchor
    # the rated force: pressing harder than overload_ratio * actuation force + overload_margin damages it
    # how a demonstrator recognises that the object gave way: the push force falls below give_ratio of its
    # peak, or (detect_lag_drop) the impedance lag shrinks as the tool lurches after a snap
    contact_mode: str = "give"  # "give": press until it gives way; "stall": push until it stops, then hold
    give_ratio: float = 0.6
    detect_lag_drop: bool = True
    follow_through: float = 0.0  # m a demonstrator keeps pushing after the object gave way
    hold_s: float = 0.3  # s a demonstrator holds after the give before retracting
    max_push_travel: float = 0.03  # m of tool travel after first contact at which a demonstrator gives up
    overload_ratio: float = 1.1
    overload_margin: float = 1.0  # N

    @property
    def xml_path(self) -> Path:
        return Path(__file__).resolve().parent / self.xml_name

    # ---- randomisation -------------------------------------------------------------------------
    def sample_params(self, rng: np.random.Generator, shift: float = 0.0) -> dict[str, float]:
        """One uniform draw per hidden parameter: in its training range, or beyond it under a physics shift
        (fardp.sim.physics_shift); either way one random number per parameter, so shift 0 draws exactly what
        it always drew for a seed and a shifted draw is that seed's draw moved beyond the range."""
        return {k: float(rng.uniform(*drawn_range(lo, hi, shift))) for k, (lo, hi) in self.param_ranges.items()}

    def sample_layout(self, rng: np.random.Generator) -> Layout:
        row_x = BLOCK_ROW_X + rng.uniform(-0.01, 0.01)
        obstacles = {
            "front_block_right": np.array([row_x + rng.uniform(-0.005, 0.005), -0.075 + rng.uniform(-0.006, 0.006), 0.06]),
            "center_post": np.array([row_x + rng.uniform(-0.005, 0.005), rng.uniform(-0.004, 0.004), 0.06]),
            "front_block_left": np.array([row_x + rng.uniform(-0.005, 0.005), 0.075 + rng.uniform(-0.006, 0.006), 0.06]),
        }
        start = np.array([START_X + rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), LANE_HEIGHT + rng.uniform(-0.005, 0.005)])
        object_pos = np.array([self.object_x + rng.uniform(-0.012, 0.012), rng.uniform(-0.015, 0.015), 0.0])
        return Layout(start=start, obstacles=obstacles, object_pos=object_pos, contact=self.contact_point(object_pos))

    # ---- object-specific -----------------------------------------------------------------------
    def contact_point(self, object_pos: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def bind(self, model: mujoco.MjModel) -> None:
        """Look up the ids this task needs (named accessors, no index arithmetic elsewhere)."""
        raise NotImplementedError

    def place(self, model: mujoco.MjModel, data: mujoco.MjData, layout: Layout, params: dict) -> None:
        """Move the object to the layout and write the hidden parameters into the model."""
        raise NotImplementedError

    def apply_forces(self, data: mujoco.MjData, params: dict) -> None:
        """Object forces MuJoCo has no element for (snap springs, double wells); called every physics step."""

    def state(self, data: mujoco.MjData, params: dict) -> TaskState:
        raise NotImplementedError

    def lowdim(self, data: mujoco.MjData) -> np.ndarray:
        """The object's pose part of the low-dim observation: anchor position and coordinate."""
        raise NotImplementedError

    def load(self, data: mujoco.MjData, contact_force: float) -> float:
        """The load checked against ``force_limit``: by default the force the tool applies."""
        return contact_force

    def actuation_force(self, params: dict) -> float:
        """The push (N, along +x) at which the object gives way; the rated force limit is derived from it."""
        raise NotImplementedError

    def force_limit(self, params: dict, state: TaskState | None = None) -> float:
        """The rated force (N) of the object, possibly depending on its current state."""
        return self.overload_ratio * self.actuation_force(params) + self.overload_margin


def body_id(model: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if i < 0:
        raise KeyError(f"model has no body {name!r}")
    return i


def joint_id(model: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if i < 0:
        raise KeyError(f"model has no joint {name!r}")
    return i


def geom_id(model: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    if i < 0:
        raise KeyError(f"model has no geom {name!r}")
    return i


@dataclass
class JointRef:
    """A 1-dof joint by name: its qpos/dof addresses."""

    qadr: int
    dadr: int

    @classmethod
    def of(cls, model: mujoco.MjModel, name: str) -> "JointRef":
        j = joint_id(model, name)
        return cls(int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j]))

