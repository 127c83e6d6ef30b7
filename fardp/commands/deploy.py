"""``fardp deploy``: run a trained policy on the robot, trial after trial, and send every trial to the lab."""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from fardp.commands.tasks import add_task_argument, task_of
from fardp.policies.registry import DEFAULT_METHOD

HELP = "run a trained policy on the robot (flexiv or sim), record each trial, upload it for annotation"
DESCRIPTION = """Deploy a trained run on a robot through the real-robot runtime: the policy runs in one thread,
the 100 Hz command layer (interpolation + p_cmd = p_policy - lambda f_ext, the simulator's own code) in
another, and safety limits (workspace box, TCP speed, contact wrench, stale-data watchdog) stop the robot
and end the trial as aborted with the reason.

  fardp deploy --policy runs/button --robot flexiv --serial Rizon4s-123456 --task dual_button_press \\
               --camera-wrist 0 --camera-third 2 --lab http://lab:8765 --token $FARDP_LAB_TOKEN

Per trial the operator is prompted to reset the scene and start; Enter stops a running trial, Ctrl-C
stops the robot and ends the session (the trial is kept, as aborted). --yes answers every prompt (tests,
scripted rehearsal on --robot sim, where the simulator also judges the outcome).

Every trial is written to OUT/episodes.zarr (the episode dataset format, cameras 10 Hz, wrench/TCP
pose/targets 30 Hz, one clock) and to OUT/trials/pending as a trial record with traces (sigma, mode,
wrench, TCP pose, commands, latency, command period). With --lab the pending trials are uploaded as
source "real", so they wait in the dashboard's annotation queue (on --robot sim as source "rehearsal": the simulator
judged them, and they never pool with the real robot's trials); without a connection they stay queued
and go up on the next run or with --upload-pending, never twice (the lab deduplicates on the trial uid).
The lab URL and token may also come from FARDP_LAB_URL / FARDP_LAB_TOKEN."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", help="run folder with the stage checkpoints (as for fardp eval)")
    add_task_argument(p, required=False)
    p.add_argument("--method", default=DEFAULT_METHOD, help=f"registered method of the run [{DEFAULT_METHOD}]")
    p.add_argument("--mode", choices=["adaptive", "l", "h"], default=None,
                   help="FA-RDP mode policy [the run's runtime.mode_policy, else adaptive where it has Stage 2]")
    p.add_argument("--tau", type=float, default=None,
                   help="FA-RDP's indicator threshold [the run's runtime.tau, else its calibration.json, else Stage 2's]")
    p.add_argument("--label", default=None,
                   help="method name stored with the trials; the lab accepts registered method names [METHOD]")
    p.add_argument("--trials", type=int, default=10, help="trials to run [10]")
    p.add_argument("--seconds", type=float, default=None, help="time limit per trial [the run's sim episode length]")
    p.add_argument("--out", default=None, help="session folder [runs/deploy/TASK-YYYYmmdd-HHMMSS]")
    p.add_argument("--lab", default=os.environ.get("FARDP_LAB_URL"), help="lab service URL [$FARDP_LAB_URL]")
    p.add_argument("--token", default=os.environ.get("FARDP_LAB_TOKEN"), help="lab API token [$FARDP_LAB_TOKEN]")
    p.add_argument("--experiment-id", type=int, default=None, help="lab experiment the trials belong to")
    p.add_argument("--upload-pending", action="store_true", help="only upload the queued trials of --out, then exit")
    p.add_argument("--yes", action="store_true", help="non-interactive: answer every operator prompt with its default")
    from fardp.rigs.robot_setup import add_robot_arguments

    add_robot_arguments(p)


def _client(args):
    if not args.lab:
        return None
    if not args.token:
        raise SystemExit("fardp deploy: --lab needs --token (or FARDP_LAB_TOKEN)")
    from fardp.tracking import Client

    return Client(args.lab, args.token, timeout=10.0, retries=2)


def _flush(queue, client, experiment_id, say) -> None:
    if client is None or not queue.pending():
        return
    r = queue.flush(client, experiment_id)
    if r.uploaded or r.repeats:
        say(f"lab: uploaded {len(r.uploaded)} trial(s)" + (f", {len(r.repeats)} already there" if r.repeats else ""))
    if r.rejected:
        say(f"lab: {len(r.rejected)} trial(s) refused for good, moved to {queue.rejected_dir} (reasons beside them): "
            + "; ".join(f"{uid}: {why}" for uid, why in r.rejected[:3]) + (" ..." if len(r.rejected) > 3 else ""))
    if r.pending:
        say(f"lab: {len(r.pending)} trial(s) stay queued in {queue.pending_dir} ({r.error})")


def load_policy(args, cfg, run_dir: Path):
    """(policy, label, settled runtime section): the options settled as for ``fardp eval`` (flag > the run's
    runtime config > its calibration > Stage 2), so that a trial's config records the τ the robot ran with."""
    from fardp.policies.registry import build_policy, method_names, runtime_options
    from fardp.policies.runtime_config import settle_runtime
    from fardp.vocabulary.runtime import tau_problem

    if args.method not in method_names():
        raise SystemExit(f"fardp deploy: unknown method {args.method!r} (methods: {', '.join(method_names())})")
    options = runtime_options(args.method)
    if args.mode not in (None, "adaptive") and "mode_policy" not in options:
        raise SystemExit(f"fardp deploy: method {args.method!r} has no --mode (it runs as trained)")
    if args.tau is not None and (why := tau_problem(args.tau)):
        raise SystemExit(f"fardp deploy: --tau {why}")
    # the lab knows methods by their registered names, so a forced mode is recorded in info, not the name;
    # adaptive: the run decides (a run without Stage 2 falls back to its one mode)
    flags = {"mode_policy": None if args.mode == "adaptive" else args.mode, "tau": args.tau,
             "threads": 1 if "threads" in options else None}  # as before: one thread
    try:
        settled = settle_runtime(args.method, run_dir, cfg, flags)
    except ValueError as e:
        raise SystemExit(f"fardp deploy: {e}") from None
    runtime = settled.options()
    if "mode_policy" in options:
        runtime.setdefault("mode_policy", None)  # unset: the run decides, not eval.mode_policy
    return build_policy(args.method, run_dir, cfg, **runtime), args.method, settled


def sim_verdict(robot) -> dict:
    info = robot.outcome()
    return {"outcome": "success" if info["success"] else "failure", "failure_category": info["failure_category"],
            "lane": info["lane"], "failure_detail": info["failure_detail"]}


def run(args) -> int:
    from fardp.robot.operator import Operator
    from fardp.robot.upload import TrialQueue

    op = Operator(interactive=not args.yes)
    client = _client(args)
    if args.upload_pending:
        if not args.out or client is None:
            raise SystemExit("fardp deploy --upload-pending needs --out (the session folder) and --lab/--token")
        queue = TrialQueue(Path(args.out) / "trials")
        _flush(queue, client, args.experiment_id, op.say)
        return 0 if not queue.pending() else 1
    if not args.policy or not args.task or not args.robot:
        raise SystemExit("fardp deploy: --policy, --task and --robot are required")
    from fardp.config import to_dict
    from fardp.data.episodes import EpisodeDatasetWriter, EpisodeError
    from fardp.eval.evaluate import sim_config_for
    from fardp.records import REHEARSAL
    from fardp.rigs.robot_setup import make_robot, safety_from_args
    from fardp.robot.trial import TrialConfig, run_trial
    from fardp.experiment import load_run_config
    from fardp.policies.runtime_config import with_runtime

    task_of(args, "deploy")
    run_dir = Path(args.policy)
    cfg = load_run_config(run_dir)
    policy, default_label, settled = load_policy(args, cfg, run_dir)
    ran = to_dict(with_runtime(cfg, settled))  # the config each trial records: the options it ran with
    out = Path(args.out or f"runs/deploy/{args.task}-{time.strftime('%Y%m%d-%H%M%S')}")
    queue = TrialQueue(out / "trials")
    writer = EpisodeDatasetWriter(out / "episodes.zarr", task=args.task, source="real", robot=args.robot)
    _flush(queue, client, args.experiment_id, op.say)  # what an earlier offline session left behind
    tcfg = TrialConfig(task=args.task, method=args.label or default_label,
                       max_seconds=args.seconds or cfg.sim.episode_seconds,
                       force_comp_lambda=cfg.sim.force_comp_lambda, force_compensation=cfg.sim.force_compensation,
                       safety=safety_from_args(args), source=REHEARSAL if args.robot == "sim" else "real")
    sim = args.robot == "sim"
    robot = make_robot(args, args.task, sim_config_for(cfg.sim, cfg.model.obs))
    interrupted, counts = False, {}
    try:
        for i in range(args.trials):
            seed = args.seed_start + i if sim else None
            if sim:
                robot.reset_scene(seed)
            if not op.wait_start(f"trial {i + 1}/{args.trials}: reset the scene"):
                break
            robot.start()
            op.arm_stop_key()
            judge = (lambda: sim_verdict(robot)) if sim else op.judge
            res = run_trial(robot, policy, tcfg, seed=seed, should_stop=op.stop_requested, judge=judge,
                            config=ran)
            rec = res.record
            rec.info["mode_policy"] = getattr(policy, "mode_policy", None)
            try:
                rec.info["episode"] = res.recorder.write(writer, attrs={
                    "seed": seed, "success": rec.outcome == "success", "source": "real", "robot": robot.name,
                    "trial_uid": rec.uid, "outcome": rec.outcome})
            except EpisodeError as e:  # e.g. aborted before the first camera frame: the trial still counts
                rec.info["episode_error"] = str(e)
            queue.enqueue(rec)
            counts[rec.outcome] = counts.get(rec.outcome, 0) + 1
            loop = rec.info["command_loop"]
            op.say(f"trial {i + 1}: {rec.outcome}" + (f" ({rec.abort_reason})" if rec.abort_reason else "")
                   + f", {rec.duration_s:.1f} s, {rec.info['policy_calls']} policy calls, command period "
                     f"median {loop['period_median_s'] * 1e3:.2f} ms, p99 error {loop['err_p99_s'] * 1e3:.2f} ms")
            _flush(queue, client, args.experiment_id, op.say)
            if res.interrupted:
                interrupted = True
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        robot.stop()
        robot.close()
    op.say(f"session {out}: " + (", ".join(f"{n} {k}" for k, n in counts.items()) or "no trials"))
    return 130 if interrupted else 0
