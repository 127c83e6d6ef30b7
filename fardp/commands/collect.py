"""``fardp collect``: record demonstrations on the robot into an episode dataset."""
from __future__ import annotations

import argparse
from pathlib import Path

from fardp.commands.tasks import add_task_argument, task_of

HELP = "record kinesthetic (or, on --robot sim, scripted) demonstrations into an episode dataset"
DESCRIPTION = """Collect demonstrations through the real-robot runtime and its multi-rate recorder: cameras at
10 Hz, wrench, TCP pose and commanded target at 30 Hz, all stamped on one clock, written in the episode
dataset format that `fardp train` reads (`fardp demos` writes the same format in simulation).

  fardp collect --robot flexiv --serial Rizon4s-123456 --task dual_button_press \\
                --camera-wrist 0 --camera-third 2 --episodes 30 --out data/button-real.zarr

--source kinesthetic (flexiv): the arm is put at low impedance and follows your hand; per episode you
are prompted to reset the scene, start, stop (Enter) and keep or discard the recording.
--source scripted (sim): the simulator's scripted demonstrator stands in for the operator, episodes
that the simulator judges failed are discarded; with --yes no prompts (rehearsal, tests).
The safety limits of `fardp deploy` apply (a violation discards the episode and stops the robot).
`fardp export lerobot --data OUT --out DIR` writes the recordings as a LeRobot dataset, like sim demos."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_task_argument(p)
    p.add_argument("--out", required=True, help="episode dataset to create or append to (zarr)")
    p.add_argument("--episodes", type=int, default=10, help="episodes to keep [10]")
    p.add_argument("--seconds", type=float, default=15.0, help="longest episode [15]")
    p.add_argument("--source", choices=["kinesthetic", "scripted"], default=None,
                   help="kinesthetic (flexiv) or scripted (sim) [by robot]")
    p.add_argument("--lane", default=None, help="scripted: force one lane (right, middle_right, middle_left, left)")
    p.add_argument("--yes", action="store_true", help="non-interactive: answer every operator prompt with its default")
    from fardp.rigs.robot_setup import add_robot_arguments

    add_robot_arguments(p)


def run(args) -> int:
    import dataclasses

    from fardp.data.episodes import EpisodeDatasetWriter, EpisodeError
    from fardp.robot.operator import Operator
    from fardp.rigs.robot_setup import make_robot, safety_from_args
    from fardp.robot.teach import KINESTHETIC_STIFFNESS, Kinesthetic
    from fardp.robot.trial import TrialConfig, run_trial
    from fardp.sim.config import SimConfig

    task_of(args, "collect")
    if args.robot is None:
        raise SystemExit("fardp collect: --robot is required: flexiv (with --serial) or sim")
    source = args.source or ("scripted" if args.robot == "sim" else "kinesthetic")
    if (source == "scripted") != (args.robot == "sim"):
        raise SystemExit("fardp collect: --source scripted needs --robot sim; --robot flexiv collects kinesthetically")
    sim = args.robot == "sim"
    robot = make_robot(args, args.task, SimConfig(cameras=False, episode_seconds=args.seconds))
    if not sim:
        robot.cfg = dataclasses.replace(robot.cfg, stiffness=KINESTHETIC_STIFFNESS)
    op = Operator(interactive=not args.yes)
    writer = EpisodeDatasetWriter(Path(args.out), task=args.task, source="real", robot=args.robot)
    # collection records the operator's motion as it is: no force correction of the commands
    tcfg = TrialConfig(task=args.task, method=source, max_seconds=args.seconds, force_compensation=sim,
                       safety=safety_from_args(args))
    kept, attempt = 0, 0
    try:
        while kept < args.episodes and attempt < 3 * args.episodes:
            seed = args.seed_start + attempt if sim else None
            attempt += 1
            if sim:
                from fardp.sim.demonstrator import ScriptedDemonstrator

                robot.reset_scene(seed)
                teacher = ScriptedDemonstrator(robot.env, lane=args.lane, seed=seed)
            else:
                teacher = Kinesthetic()
            if not op.wait_start(f"episode {kept + 1}/{args.episodes}: reset the scene"):
                break
            robot.start()
            op.arm_stop_key()
            res = run_trial(robot, teacher, tcfg, seed=seed, should_stop=op.stop_requested,
                            judge=(lambda: _sim_judge(robot)) if sim else (lambda: {}))
            rec = res.record
            keep = rec.outcome == "success" if sim else rec.outcome != "aborted"
            if rec.outcome == "aborted":
                op.say(f"episode discarded: {rec.abort_reason}")
            elif not sim:
                keep = op.ask("keep this demonstration? [Y/n] ", "y") != "n"
            if keep:
                try:
                    name = res.recorder.write(writer, attrs={"seed": seed, "lane": rec.lane, "success": True,
                                                             "source": "real", "robot": robot.name, "teacher": source})
                    kept += 1
                    op.say(f"kept {name} ({rec.duration_s:.1f} s)")
                except EpisodeError as e:
                    op.say(f"episode discarded: {e}")
            elif rec.outcome != "aborted":
                op.say(f"episode discarded ({rec.outcome})")
            if res.interrupted:
                break
    finally:
        robot.stop()
        robot.close()
    op.say(f"{args.out}: {kept} episode(s) kept")
    return 0 if kept else 1


def _sim_judge(robot) -> dict:
    info = robot.outcome()
    return {"outcome": "success" if info["success"] else "failure", "failure_category": info["failure_category"],
            "lane": info["lane"]}
