"""Command-line options shared by ``fardp deploy`` and ``fardp collect``: which robot, its cameras and
the safety limits, turned into a started-ready :class:`~fardp.robot.base.Robot` and a SafetyConfig."""
from __future__ import annotations

import argparse

from fardp.robot.safety import SafetyConfig
from fardp.seeds import CALIBRATION

# The simulated robot runs physics in a Python thread beside the policy; on a loaded host it can fall a
# few hundred ms behind real time, which is no hazard in simulation, so its watchdog is looser.
SIM_STALE_S = 0.5


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("robot")
    g.add_argument("--robot", choices=["flexiv", "sim"], default=None,
                   help="flexiv: a Flexiv Rizon through flexivrdk 2.1; sim: the MuJoCo task in real time "
                        "(same runtime, for rehearsal and tests)")
    g.add_argument("--serial", default=None, help="Flexiv robot serial number, e.g. Rizon4s-123456 (--robot flexiv)")
    g.add_argument("--camera-wrist", default=None, help="OpenCV device (index or URL) of the wrist camera (flexiv)")
    g.add_argument("--camera-third", default=None, help="OpenCV device of the fixed third-view camera (flexiv)")
    g.add_argument("--image-size", type=int, default=96, help="camera frames are resized to this square size [96]")
    g.add_argument("--seed-start", type=int, default=CALIBRATION.start,
                   help=f"sim robot: scene seed of the first trial [{CALIBRATION.start}, the calibration block]")
    s = p.add_argument_group("safety (each violation stops the robot and aborts the trial)")
    d = SafetyConfig()
    s.add_argument("--workspace", default=None, metavar="X0,Y0,Z0,X1,Y1,Z1",
                   help=f"TCP box in the world frame, metres [{','.join(map(str, d.workspace_lo + d.workspace_hi))}]")
    s.add_argument("--max-speed", type=float, default=d.max_speed, help=f"m/s [{d.max_speed}]")
    s.add_argument("--max-force", type=float, default=d.max_force, help=f"contact force, N [{d.max_force}]")
    s.add_argument("--max-torque", type=float, default=d.max_torque, help=f"contact torque, Nm [{d.max_torque}]")
    s.add_argument("--stale-ms", type=float, default=None,
                   help=f"watchdog: robot data older than this stops the robot [{d.stale_s * 1e3:.0f}; "
                        f"{SIM_STALE_S * 1e3:.0f} for --robot sim]")


def safety_from_args(args) -> SafetyConfig:
    stale_s = args.stale_ms / 1e3 if args.stale_ms is not None else (
        SIM_STALE_S if args.robot == "sim" else SafetyConfig.stale_s)
    kw = dict(max_speed=args.max_speed, max_force=args.max_force, max_torque=args.max_torque, stale_s=stale_s)
    if args.workspace:
        try:
            v = [float(x) for x in args.workspace.split(",")]
        except ValueError:
            v = []
        if len(v) != 6 or any(a >= b for a, b in zip(v[:3], v[3:])):
            raise SystemExit("--workspace needs six numbers X0,Y0,Z0,X1,Y1,Z1 with X0<X1, Y0<Y1, Z0<Z1")
        kw.update(workspace_lo=tuple(v[:3]), workspace_hi=tuple(v[3:]))
    return SafetyConfig(**kw)


def make_robot(args, task: str, sim_cfg=None):
    """The robot the options name (not started)."""
    if args.robot is None:
        raise SystemExit("--robot is required: flexiv (with --serial) or sim")
    if args.robot == "sim":
        from fardp.rigs.sim_robot import SimRobot

        return SimRobot(task, sim_cfg, seed=args.seed_start)
    if not args.serial:
        raise SystemExit("--robot flexiv needs --serial (the robot's serial number, e.g. Rizon4s-123456)")
    from fardp.robot.cameras import CameraConfig
    from fardp.robot.flexiv import FlexivConfig, FlexivRobot

    cams = [CameraConfig(name, _device(dev), args.image_size)
            for name, dev in (("rgb_wrist", args.camera_wrist), ("rgb_third", args.camera_third)) if dev is not None]
    return FlexivRobot(FlexivConfig(serial=args.serial, cameras=cams))


def _device(d: str):
    return int(d) if d.isdigit() else d
