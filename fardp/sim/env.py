"""The simulated robot cell: one contact task, the impedance carriage, the F/T sensor model, the 100 Hz
command layer, cameras, and the automatic outcome. Gymnasium-style::

    env = make_env("dual_button_press", SimConfig(cameras=False))
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(PolicyStep(target, hold=1/30))

``step(action, duration)`` hands a new policy target to the command layer (``None`` keeps the previous
one) and advances simulated time by ``duration`` (default: the step's ``hold``, else 1/30 s).
``advance(seconds)`` runs time on under the current target (the rollout harness uses it for latency).
Time is kept by a 10 ms control tick (5 physics steps of 2 ms); 30 Hz streams are sampled at the first
tick at or after each grid instant, cameras every 10th tick.
"""
from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from fardp.control.command_layer import CommandLayer
from fardp.interfaces import CAMERA_HISTORY, CAMERA_HZ, HISTORY, WRENCH_HZ, PolicyStep
from fardp.sim.config import SimConfig
from fardp.sim.lanes import classify_lane
from fardp.sim.outcome import OutcomeTracker
from fardp.sim.physics_shift import check_physics_shift
from fardp.sim.tasks import get_task
from fardp.sim.tasks.base import OBSTACLES, ContactTask, Layout, body_id, joint_id
from fardp.sim.wrench import WrenchSensorModel

CONTROL_DT = 0.01
TOOL_QUAT = np.array([1.0, 0.0, 0.0, 0.0])  # the tool does not rotate: TCP frame = world frame
KNOCK_DISTANCE = 0.008  # m an obstacle may move before it counts as knocked
KNOCK_TILT = 0.15  # rad
RESET_OPTIONS = ("params", "layout_seed", "params_seed", "layout", "lane", "physics_shift")
CAMERAS = ("wrist", "third")


class ContactEnv:
    def __init__(self, task: ContactTask, cfg: SimConfig | None = None):
        self.task = task
        self.cfg = cfg or SimConfig()
        self.model = mujoco.MjModel.from_xml_path(str(task.xml_path))
        self.data = mujoco.MjData(self.model)
        task.bind(self.model)
        self.substeps = int(round(CONTROL_DT / self.model.opt.timestep))
        self._bind_scene()
        self.renderer = mujoco.Renderer(self.model, self.cfg.image_size, self.cfg.image_size) if self.cfg.cameras else None
        self.commands = CommandLayer(self.cfg.force_comp_lambda)
        self.recorder = None
        self.layout: Layout | None = None
        self.params: dict = {}
        self.physics_shift = 0.0
        self.requested_lane: str | None = None

    # ---- named accessors -----------------------------------------------------------------------
    def _bind_scene(self) -> None:
        m = self.model
        self.carriage_q = np.array([m.jnt_qposadr[joint_id(m, f"carriage_{a}")] for a in "xyz"])
        self.carriage_v = np.array([m.jnt_dofadr[joint_id(m, f"carriage_{a}")] for a in "xyz"])
        self.actuators = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"act_{a}") for a in "xyz"])
        self.ft_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ft_site")
        self.ft_force = int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "ft_force")])
        self.ft_torque = int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "ft_torque")])
        tool = body_id(m, "tool")
        self.tool_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == tool}
        name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)  # noqa: E731
        self.correct_geoms = {g for g in range(m.ngeom) if name(g) in self.task.correct_geoms}
        self.wrong_geoms = {g for g in range(m.ngeom) if name(g) in self.task.wrong_geoms}
        self.obstacle_bodies = {n: body_id(m, n) for n in OBSTACLES}
        self.obstacle_qadr = {n: int(m.jnt_qposadr[joint_id(m, n)]) for n in OBSTACLES}

    # ---- reset ---------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """New episode. ``seed`` fixes everything; ``options`` may override parts of it:
        ``params`` (dict of hidden parameters), ``params_seed`` / ``layout_seed`` (draw those parts from
        another seed), ``layout`` (a :class:`Layout`), ``lane`` (a lane request for a scripted
        demonstrator; the environment itself ignores it, ``info["lane"]`` is always read off the path),
        ``physics_shift`` (draw the hidden parameters beyond their training range, fardp.sim.physics_shift;
        0, the default, is the training range; ``info["physics_shift"]`` says which ran)."""
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise KeyError(f"unknown reset option(s) {sorted(unknown)}; known: {', '.join(RESET_OPTIONS)}")
        self.requested_lane = options.get("lane")
        seed = int(np.random.SeedSequence().entropy % (2**31)) if seed is None else int(seed)
        self.seed = seed
        layout_rng = np.random.default_rng([options.get("layout_seed", seed), 0])
        params_rng = np.random.default_rng([options.get("params_seed", seed), 1])
        self.layout = options.get("layout") or self.task.sample_layout(layout_rng)
        self.physics_shift = check_physics_shift(options.get("physics_shift", 0.0))
        self.params = self.task.sample_params(params_rng, self.physics_shift)
        for k, v in (options.get("params") or {}).items():
            if k not in self.params:
                raise KeyError(f"unknown hidden parameter {k!r} for {self.task.name}; known: {', '.join(self.params)}")
            self.params[k] = float(v)

        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for n, q in self.obstacle_qadr.items():
            d.qpos[q:q + 3] = self.layout.obstacles[n]
            d.qpos[q + 3:q + 7] = (1, 0, 0, 0)
        self.task.place(m, d, self.layout, self.params)
        d.qpos[self.carriage_q] = self.layout.start
        d.ctrl[self.actuators] = self.layout.start
        mujoco.mj_forward(m, d)
        for _ in range(50):  # let the obstacles settle onto the table before the clock starts
            self.task.apply_forces(d, self.params)
            mujoco.mj_step(m, d)
        d.time = 0.0
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        self._tare = self._raw_wrench()  # tool weight and settling offsets: a real F/T sensor is tared too
        self.obstacle_start = {n: d.xpos[b].copy() for n, b in self.obstacle_bodies.items()}
        self.obstacle_start_zaxis = {n: d.xmat[b].reshape(3, 3)[:, 2].copy() for n, b in self.obstacle_bodies.items()}

        self.sensor = WrenchSensorModel(self.cfg.wrench_noise_std, self.cfg.wrench_bias_drift,
                                        self.cfg.wrench_latency_s, np.random.default_rng([seed, 2]))
        self.sensor.reset(0.0)
        start_pose = np.concatenate([self.layout.start, TOOL_QUAT])
        self.commands.reset(0.0, start_pose)
        self.outcome = OutcomeTracker(self.task.force_limit(self.params))
        self._tick = 0
        self._next_grid_t = 0.0
        self._cmd = start_pose.copy()
        self._measured = np.zeros(6)
        self._path_xy: list = []
        self._lane: str | None = None
        self._contact = self._scan_contacts()
        self._state = self.task.state(d, self.params)
        self._wrench_hist = deque(maxlen=HISTORY)
        self._pose_hist = deque(maxlen=HISTORY)
        self._image_hist = deque(maxlen=CAMERA_HISTORY)
        self.trace_rows: list = []
        self._last_grid = None
        self._sample_grid()
        self._sample_cameras()
        return self._obs(), self._info()

    # ---- stepping ------------------------------------------------------------------------------
    def step(self, action: PolicyStep | np.ndarray | None = None, duration: float | None = None):
        """Apply ``action`` (a PolicyStep, a (7,) pose target, or None to keep the current target) and run
        for ``duration`` s. Returns (obs, reward, terminated, truncated, info); reward is 1 on success."""
        hold = None
        if isinstance(action, PolicyStep):
            hold, target = float(action.hold), action.target
        else:
            target = action
        if duration is None:
            duration = hold if hold is not None else 1.0 / WRENCH_HZ
        if target is not None:
            self.commands.set_target(self.data.time, np.asarray(target, dtype=np.float64),
                                     duration if hold is None else hold)
        self.advance(duration)
        info = self._info()
        truncated = self._timed_out()
        terminated = self.episode_over and not truncated
        return self._obs(), float(info["success"]), terminated, truncated, info

    def advance(self, seconds: float) -> None:
        """Run simulated time on by ``seconds`` under the current command (stops once the episode ends)."""
        t_end = self.data.time + float(seconds)
        while self.data.time < t_end - 1e-9 and not self.episode_over:
            self._control_tick()

    @property
    def episode_over(self) -> bool:
        """No more stepping: failed, timed out, or succeeded (unless ``end_on_success`` is off)."""
        if self._timed_out():
            return True
        return self.outcome.status == "failure" or (self.outcome.done and self.cfg.end_on_success)

    def _timed_out(self) -> bool:
        return self.data.time >= self.cfg.episode_seconds - 1e-9

    def _control_tick(self) -> None:
        m, d = self.model, self.data
        t = d.time
        self._measured = self.sensor.measure(t, self._raw_wrench() - self._tare)
        f_comp = self._measured[:3] if self.cfg.force_compensation else None
        self._cmd = self.commands.command(t, f_comp)
        d.ctrl[self.actuators] = self._cmd[:3]
        for _ in range(self.substeps):
            self.task.apply_forces(d, self.params)
            mujoco.mj_step(m, d)
        self._tick += 1
        self._after_tick()

    def _after_tick(self) -> None:
        d = self.data
        t = d.time
        tcp = d.qpos[self.carriage_q]
        self._path_xy.append((tcp[0], tcp[1]))
        if self._lane is None and len(self._path_xy) % 5 == 0:
            self._lane = classify_lane(np.asarray(self._path_xy), self.layout.obstacles)
        self._contact = self._scan_contacts()
        self._state = self.task.state(d, self.params)
        self.outcome.update(t, touching_correct=self._contact["correct"], touching_wrong=self._contact["wrong"],
                            event=self._state.event, final_ok=self._state.final_ok, knocked=self._knocked(),
                            contact_force=self.task.load(d, float(np.linalg.norm(self._contact["force"]))),
                            force_limit=self.task.force_limit(self.params, self._state))
        if self._timed_out() and not self.outcome.done:
            self.outcome.finish(touching_correct=self._contact["correct"], final_ok=self._state.final_ok)
        if t >= self._next_grid_t - 1e-9:
            self._sample_grid()
        if self._tick % int(round(1.0 / (CAMERA_HZ * CONTROL_DT))) == 0:
            self._sample_cameras()

    # ---- sensing -------------------------------------------------------------------------------
    def _raw_wrench(self) -> np.ndarray:
        """World-frame force/torque the carriage applies to the tool (= what the tool applies to the
        world, once the tool's own weight is tared out)."""
        d = self.data
        rot = d.site_xmat[self.ft_site].reshape(3, 3)
        f = rot @ d.sensordata[self.ft_force:self.ft_force + 3]
        tq = rot @ d.sensordata[self.ft_torque:self.ft_torque + 3]
        return np.concatenate([f, tq])

    def _scan_contacts(self) -> dict:
        """True contact force the tool applies (world frame) and which kinds of geoms it touches."""
        m, d = self.model, self.data
        force = np.zeros(3)
        touching, correct, wrong = False, False, False
        buf = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self.tool_geoms:
                other, sign = g2, -1.0
            elif g2 in self.tool_geoms:
                other, sign = g1, 1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, buf)
            f_world = c.frame.reshape(3, 3).T @ buf[:3]  # force of geom1 on geom2, world frame
            # the tool's force on the other geom: +f if the tool is geom1, -f if it is geom2
            force += -sign * f_world
            touching = True
            correct |= other in self.correct_geoms
            wrong |= other in self.wrong_geoms
        return {"force": force, "touching": touching, "correct": correct, "wrong": wrong}

    def _knocked(self) -> bool:
        d = self.data
        for n, b in self.obstacle_bodies.items():
            if np.linalg.norm(d.xpos[b] - self.obstacle_start[n]) > KNOCK_DISTANCE:
                return True
            z = d.xmat[b].reshape(3, 3)[:, 2]
            if np.arccos(np.clip(z @ self.obstacle_start_zaxis[n], -1, 1)) > KNOCK_TILT:
                return True
        return False

    @property
    def stiffness(self) -> float:
        """Translational stiffness (N/m) of the impedance carriage (its position actuators' kp)."""
        return float(self.model.actuator_gainprm[self.actuators[0], 0])

    def tcp_pose(self) -> np.ndarray:
        return np.concatenate([self.data.qpos[self.carriage_q], TOOL_QUAT])

    def lowdim(self) -> np.ndarray:
        """Object poses: the task object (anchor xyz + its coordinate) then each obstacle's xyz (13,)."""
        d = self.data
        return np.concatenate([self.task.lowdim(d)] + [d.xpos[self.obstacle_bodies[n]] for n in OBSTACLES]).astype(np.float32)

    def render(self, camera: str) -> np.ndarray:
        if self.renderer is None:
            raise RuntimeError("cameras are off (SimConfig.cameras=False)")
        if camera not in CAMERAS:
            raise KeyError(f"unknown camera {camera!r}; cameras: {', '.join(CAMERAS)}")
        self.renderer.update_scene(self.data, camera=camera)
        return self.renderer.render().copy()

    def attach_recorder(self, recorder) -> None:
        """Feed a :class:`fardp.recorder.MultiRateRecorder` from now on (None detaches), starting
        with the newest samples already taken (those of t = 0 right after ``reset``)."""
        self.recorder = recorder
        if recorder is None:
            return
        if self._last_grid is not None:
            t, wrench, pose, target = self._last_grid
            recorder.add("wrench", t, wrench)
            recorder.add("tcp_pose", t, pose)
            recorder.add("tcp_target", t, target)
        frame = self._image_hist[-1] if self._image_hist else None
        if frame is not None:
            for cam in CAMERAS:
                if cam in frame:
                    recorder.add(f"rgb_{cam}", frame["t"], frame[cam])
            if "lowdim" in frame:
                recorder.add("lowdim", frame["t"], frame["lowdim"])

    def _sample_grid(self) -> None:
        t = self.data.time
        pose = self.tcp_pose()
        target = self.commands.policy_target(t)
        self._last_grid = (t, self._measured.copy(), pose, target)
        self._wrench_hist.append((t, self._measured.copy()))
        self._pose_hist.append(pose)
        c, o = self._contact, self.outcome
        # the object channels say when the press gave way and how close the load came to the rating
        self.trace_rows.append((t, *pose[:3], *self._cmd[:3], *target[:3], *self._measured,
                                float(c["touching"]), float(np.linalg.norm(c["force"])),
                                float(self._state.q), float(o.event_seen), float(o.filtered_force),
                                float(self.task.force_limit(self.params, self._state))))
        if self.recorder is not None:
            self.recorder.add("wrench", t, self._measured)
            self.recorder.add("tcp_pose", t, pose)
            self.recorder.add("tcp_target", t, target)
        while self._next_grid_t <= t + 1e-9:
            self._next_grid_t += 1.0 / WRENCH_HZ

    def _sample_cameras(self) -> None:
        t = self.data.time
        frame = {"t": t}
        if self.renderer is not None:
            for cam in CAMERAS:
                frame[cam] = self.render(cam)
        if self.cfg.lowdim:
            frame["lowdim"] = self.lowdim()
        self._image_hist.append(frame)
        if self.recorder is not None:
            for cam in CAMERAS:
                if cam in frame:
                    self.recorder.add(f"rgb_{cam}", t, frame[cam])
            if "lowdim" in frame:
                self.recorder.add("lowdim", t, frame["lowdim"])

    # ---- observation / info --------------------------------------------------------------------
    def _obs(self) -> dict:
        w = list(self._wrench_hist)
        w = [w[0]] * (HISTORY - len(w)) + w  # pad at the start of an episode by repeating the first sample
        poses = list(self._pose_hist)
        poses = [poses[0]] * (HISTORY - len(poses)) + poses
        frames = list(self._image_hist)
        frames = [frames[0]] * (CAMERA_HISTORY - len(frames)) + frames
        obs = {
            "t": float(self.data.time),
            "tcp_pose": self.tcp_pose(),
            "tcp_pose_hist": np.asarray(poses),
            "wrench": np.asarray([s for _, s in w]),
            "wrench_t": np.asarray([t for t, _ in w]),
            "image_t": np.asarray([f["t"] for f in frames]),
        }
        if self.renderer is not None:
            for cam in CAMERAS:
                obs[f"rgb_{cam}"] = np.stack([f[cam] for f in frames])
        if self.cfg.lowdim:
            obs["lowdim"] = np.stack([f["lowdim"] for f in frames])
        return obs

    def _info(self) -> dict:
        o = self.outcome
        c = self._contact
        return {
            "t": float(self.data.time),
            "success": o.status == "success",
            "outcome": o.status,
            "failure_category": o.failure_category,
            "failure_detail": o.failure_detail,
            "contact": bool(c["touching"]),
            "contact_force": c["force"].copy(),
            "contact_force_norm": float(np.linalg.norm(c["force"])),
            "lane": self._lane if self._lane is not None else classify_lane(np.asarray(self._path_xy or [self.layout.start[:2]]), self.layout.obstacles),
            "event": bool(o.event_seen),
            "object_q": self._state.q,
            "params": dict(self.params),
            "physics_shift": self.physics_shift,
            "layout": self.layout.to_dict(),
        }

    def trace(self) -> dict[str, np.ndarray]:
        """The 30 Hz trace of the episode so far: channel -> (N,) array, plus "t". ``object_q`` is the object's
        coordinate, ``event`` 1 from the click / toggle / tip on, ``load`` the filtered load that the overload
        rule compares with ``load_limit``."""
        names = ("t", "tcp_x", "tcp_y", "tcp_z", "cmd_x", "cmd_y", "cmd_z", "target_x", "target_y", "target_z",
                 "fx", "fy", "fz", "tx", "ty", "tz", "contact", "contact_force", "object_q", "event", "load",
                 "load_limit")
        rows = np.asarray(self.trace_rows, dtype=np.float64)
        return {n: rows[:, i] for i, n in enumerate(names)}

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far (name -> count), empty when the physics stayed healthy."""
        out = {}
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            n = int(self.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def make_env(task: str | ContactTask, cfg: SimConfig | None = None) -> ContactEnv:
    """An environment for a task name (see fardp.sim.tasks.TASK_NAMES) or task object."""
    return ContactEnv(get_task(task) if isinstance(task, str) else task, cfg)
