"""``fardp-lab``: run the lab service.

    fardp-lab up [--data-dir DIR] [--viewer-port N]  migrations, admin token on first start, then API + worker + viewer
    fardp-lab migrate               apply Alembic revisions to FARDP_DATABASE_URL
    fardp-lab token NAME [--role R [--set-role]]  create a user (if new) and print a fresh token
    fardp-lab api | worker | viewer one process (what docker-compose runs)
    fardp-lab reap                  one reaper pass (requeue or mark lost the jobs of dead workers)
    fardp-lab import-results FILE [--experiment NAME] [--create]  a committed results file (benchmarks/results/)
                                    as an experiment of the lab, or as its campaign where campaigns/ holds its
                                    spec (a new lab only with --create)
    fardp-lab campaign submit FILE [--rows R,.. --tasks T,.. --train-seeds S,..]  a campaign spec
                                    (campaigns/*.yaml): its jobs (of that part only) go to the workers
    fardp-lab campaign status|tables|verdicts|export|pause|resume NAME [--json]
    fardp-lab campaign export-cells NAME --out DIR [--weights] [--unfinished]  as files to commit: its
                                    finished cells (and networks, and unfinished trainings to go on from)

token and import-results find the lab as up does (--data-dir, else FARDP_DATA_DIR, else ./.lab) and, where
there is none, say in one line which folder they looked in.
"""
from __future__ import annotations

import argparse
import os
import signal
import sqlite3
import sys
import time
from pathlib import Path

from backend.settings import Settings


def _settings(args) -> Settings:
    # --data-dir wins over FARDP_DATA_DIR; children inherit it through the environment.
    if getattr(args, "data_dir", None):
        os.environ["FARDP_DATA_DIR"] = str(Path(args.data_dir).resolve())
    from pydantic import ValidationError

    from backend.settings import get_settings

    get_settings.cache_clear()
    try:
        return get_settings()
    except ValidationError as e:  # a bad FARDP_* setting: one line each, naming it, instead of a traceback
        lines = [f"FARDP_{'_'.join(map(str, err['loc'])).upper()}: {err['msg']}".replace("Value error, ", "")
                 for err in e.errors()]
        raise SystemExit("fardp-lab: bad setting(s):\n  " + "\n  ".join(lines)) from None


def prepare(settings: Settings) -> str | None:
    """Create the data directory, put the SQLite broker in WAL mode, migrate, first admin token."""
    from backend.auth.service import ensure_admin
    from backend.broker import declare_queues, transport_options
    from backend.db import make_engine, make_session_factory
    from backend.migrate import upgrade

    settings.resolved_data_dir.mkdir(parents=True, exist_ok=True)
    settings.resolved_artifact_root.mkdir(parents=True, exist_ok=True)
    broker = settings.resolved_broker_url
    if broker.startswith("sqla+sqlite:///"):
        with sqlite3.connect(broker[len("sqla+sqlite:///"):]) as conn:  # WAL is a property of the file
            conn.execute("PRAGMA journal_mode=WAL")
    declare_queues(broker, settings.served_queues, options=transport_options(settings))
    upgrade(settings.resolved_database_url)
    engine = make_engine(settings.resolved_database_url)
    with make_session_factory(engine)() as session:
        token = ensure_admin(session)
        session.commit()
    engine.dispose()
    if token and settings.resolved_database_url.startswith("sqlite"):
        path = settings.resolved_data_dir / "admin-token.txt"
        path.write_text(token + "\n")
        path.chmod(0o600)
    return token


def _children(settings: Settings, with_worker: bool, with_viewer: bool) -> dict[str, list[str]]:
    py = sys.executable
    cmds = {"api": [py, "-m", "uvicorn", "backend.asgi:app", "--host", settings.api_host,
                    "--port", str(settings.api_port), "--log-level", "warning"]}
    if with_worker:
        # prefork with one child: worker_max_tasks_per_child replaces the child after each job
        cmds["worker"] = [py, "-m", "celery", "-A", "backend.worker.celery_app", "worker", "--pool=prefork",
                          "-c", "1", "-Q", ",".join(settings.served_queues), "--loglevel=INFO", "--without-gossip",
                          "--without-mingle"]
    if with_viewer:
        cmds["viewer"] = [py, "-m", "backend.viewer.server", "--host", settings.viewer_host,
                          "--port", str(settings.viewer_port)]
    return cmds


def _existing_lab(args, command: str, hint: str = "") -> Settings | None:
    """The settings of the lab ``up`` would run (same data folder), or None after one line on stderr naming
    where no lab was found."""
    from backend import labdir

    source = labdir.data_dir_source(getattr(args, "data_dir", None))
    settings = _settings(args)
    try:
        labdir.check(settings, source)
    except labdir.NoLab as e:
        print(f"fardp-lab {command}: {e}{hint}", file=sys.stderr)
        return None
    return settings


def up(args) -> int:
    if args.host:
        os.environ["FARDP_API_HOST"] = args.host
    if args.port:
        os.environ["FARDP_API_PORT"] = str(args.port)
    if args.viewer_port:
        os.environ["FARDP_VIEWER_PORT"] = str(args.viewer_port)  # the viewer child and the pages read it
    settings = _settings(args)
    token = prepare(settings)
    from backend.supervisor import Supervisor

    sup = Supervisor(_children(settings, not args.no_worker, not args.no_viewer))
    sup.start()
    url = f"http://{settings.api_host}:{settings.api_port}"
    print(f"fardp lab: API {url}/api/v1 (docs {url}/api/v1/docs), viewer http://{settings.viewer_host}:"
          f"{settings.viewer_port}, data {settings.resolved_data_dir}", flush=True)
    if token:
        print(f"fardp lab: admin token (shown once; also in {settings.resolved_data_dir / 'admin-token.txt'} "
              f"for the embedded database): {token}", flush=True)
    stopping = False

    def _stop(*_):
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    code = 0
    while not stopping:
        if not sup.poll():  # a child that keeps dying: stop everything
            code = 1
            break
        time.sleep(0.2)
    sup.stop(grace_s=settings.stop_grace_s)
    return code


def token(args) -> int:
    from backend.auth import service
    from backend.db import make_engine, make_session_factory
    from backend.errors import AppError

    settings = _existing_lab(args, "token")
    if settings is None:
        return 2
    engine = make_engine(settings.resolved_database_url)
    with make_session_factory(engine)() as s:
        try:  # the role rules are the service's, the same the dashboard's users page follows
            _, said, tok = service.token_for_name(s, args.name, args.role, args.set_role)
        except AppError as e:
            more = (f" Add --set-role to change its role to {args.role} (its existing tokens change with it), or "
                    "leave out --role.") if "current_role" in e.extra else ""
            print(f"fardp-lab token: {e.message.removeprefix('role: ')}.{more}", file=sys.stderr)
            return 2
        s.commit()
    print(f"fardp-lab token: {said}; new token follows", file=sys.stderr)
    print(tok)
    return 0


def import_results(args) -> int:
    """Into the lab ``up`` runs (a new one only with ``--create``): migrate if needed, then import the campaign
    (``backend.experiments.campaign``) in one transaction."""
    from backend.db import make_engine, make_session_factory
    from backend.errors import AppError
    from backend.artifacts.store import ArtifactStore
    from backend.campaigns.imports import import_into_campaign, spec_for
    from backend.experiments.campaign import import_campaign

    settings = _settings(args) if args.create else _existing_lab(args, "import-results",
                                                                 " (or add --create to make a new lab there)")
    if settings is None:
        return 2
    token_ = prepare(settings)
    if token_:
        print(f"admin token (shown once): {token_}", file=sys.stderr)
    engine = make_engine(settings.resolved_database_url)
    try:
        with make_session_factory(engine)() as s:
            try:
                spec = Path(args.spec) if args.spec else (None if args.experiment else spec_for(Path(args.file)))
                if spec is not None:  # a committed campaign spec: the cells become that campaign's
                    rows = set(_listed(args.rows, command="import-results")) if args.rows else None
                    report, camp = import_into_campaign(s, Path(args.file), spec, rows=rows,
                                                        store=ArtifactStore.from_settings(settings))
                    print(f"fardp-lab import-results: campaign {camp.name!r} (id {camp.id}) from {spec}")
                else:
                    report = import_campaign(s, Path(args.file), args.experiment)
            except AppError as e:  # nothing was committed: the import is all or nothing
                print(f"fardp-lab import-results: {e.message}", file=sys.stderr)
                return 2
            except OSError as e:  # a file that cannot be read (permissions, a folder named as a file)
                print(f"fardp-lab import-results: {e.filename or args.file}: cannot be read ({e.strerror})",
                      file=sys.stderr)
                return 2
            s.commit()
    finally:
        engine.dispose()
    for c in report.cells:
        print(f"  {c.path}: {c.method} on {c.task}, {c.k}/{c.n} successes, {c.created} new")
    for _, m, what in report.carried:
        print(f"  {m['node']} (unfinished, {m.get('stage')} step {m.get('step')}): {what}")
    print(f"fardp-lab import-results: experiment {report.experiment!r} (id {report.experiment_id}): "
          f"{len(report.cells)} cells, {report.trials} trials, {report.created} new "
          f"(/results?experiment_id={report.experiment_id})")
    return 0


def campaign(args) -> int:
    """``fardp-lab campaign ...`` on the lab's database (as the API's reaper does, it queues what can run)."""
    import json

    from backend.campaigns import report, service
    from backend.db import make_engine, make_session_factory
    from backend.errors import AppError
    from backend.jobs.dispatch import Dispatcher

    settings = _settings(args)
    prepare(settings)
    engine = make_engine(settings.resolved_database_url)
    dispatcher = Dispatcher(settings)
    out = sys.stdout
    try:
        with make_session_factory(engine)() as s:
            try:
                if args.action == "submit":
                    scope = {k: v for k, v in (("rows", _listed(args.rows)), ("tasks", _listed(args.tasks)),
                                               ("train_seeds", _listed(args.train_seeds, int))) if v}
                    camp, created = service.submit(s, Path(args.target).read_text(), None, dispatcher, settings,
                                                   scope or None)
                    service.commit(s)
                    print(f"fardp-lab campaign: {camp.name!r} (id {camp.id}, experiment {camp.experiment_id}): "
                          f"{len(created)} job(s) queued", file=out)
                    return 0
                camp = service.get(s, args.target)
                if args.action == "pause":
                    n = service.pause(s, camp)
                    service.commit(s)
                    print(f"fardp-lab campaign: {camp.name!r} paused ({n} queued job(s) cancelled)", file=out)
                    return 0
                if args.action == "resume":
                    n, created = service.resume(s, camp, dispatcher, settings)
                    service.commit(s)
                    print(f"fardp-lab campaign: {camp.name!r} resumed ({n} job(s) requeued, {len(created)} new)",
                          file=out)
                    return 0
                if camp.status == "running":  # every look queues what has become ready
                    service.advance(s, camp, dispatcher, settings)
                    service.commit(s)
                if args.action == "status":
                    st = report.status(s, camp)
                    if args.json:
                        print(json.dumps(st), file=out)
                    else:
                        print(f"{st['campaign']}: {st['status']}, {st['jobs']} job(s); cells "
                              + ", ".join(f"{k} {v}" for k, v in sorted(st["counts"].items())), file=out)
                        for c in st["cells"]:
                            print(f"  {c['row']:<16} {c['task']:<20} seed {c['train_seed']:<3} {c['block']:<12} "
                                  f"{c['state']:<10} {c['detail']}", file=out)
                elif args.action == "tables":
                    if args.json:
                        for c in report.cells(s, camp):
                            print(json.dumps(c), file=out)
                    else:
                        t = report.tables(s, camp)
                        for table in t["tables"]:
                            print(f"\n{table['title']} ({table['block']} block)", file=out)
                            print(f"{'row':<40}" + "".join(f"{x['label']:>22}" for x in t["tasks"]), file=out)
                            for r in table["rows"]:
                                print(f"{r['label']:<40}" + "".join(f"{r['cells'][x['name']]['text']:>22}"
                                                                    for x in t["tasks"]), file=out)
                elif args.action == "verdicts":
                    v = report.verdicts(s, camp)
                    if args.json:
                        print(json.dumps(v), file=out)
                    for block in ([] if args.json else v):
                        print(f"{block['block']} block\n{block['text']}", file=out)
                elif args.action == "export":
                    for r in report.trial_rows(s, camp):
                        print(json.dumps(r), file=out)
                elif args.action == "export-cells":
                    return _export_cells(s, camp, settings, args, out)
                service.commit(s)
            except AppError as e:
                print(f"fardp-lab campaign {args.action}: {e.message}", file=sys.stderr)
                return 2
    finally:
        engine.dispose()
    return 0


def _listed(text: str | None, kind=str, command: str = "campaign submit") -> list | None:
    """A comma-separated option as a list (``--train-seeds 1,2`` -> [1, 2]); None when not given."""
    if not text:
        return None
    try:
        return [kind(x.strip()) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"fardp-lab {command}: {text!r}: not a comma-separated list of {kind.__name__}") from None


def _export_cells(session, camp, settings, args, out) -> int:
    """``fardp-lab campaign export-cells NAME --out DIR [--weights]`` (``backend.campaigns.cells``)."""
    from backend.artifacts.store import ArtifactStore
    from backend.campaigns import cells

    if not args.out:
        print("fardp-lab campaign export-cells: --out DIR is required (where the cell files go)", file=sys.stderr)
        return 2
    root = Path(args.out)
    written = cells.export(session, camp, ArtifactStore.from_settings(settings), root, weights=args.weights,
                           unfinished=args.unfinished,
                           on_file=lambda p: print(f"  {p.relative_to(root) if p.is_relative_to(root) else p}",
                                                   file=out, flush=True))
    print(f"fardp-lab campaign export-cells: {camp.name!r}: {len(written)} file(s) and folder(s) under {root} "
          f"(import them with: fardp-lab import-results {root} --spec campaigns/{camp.name}.yaml)", file=out)
    return 0


def console_main() -> int:
    """The ``fardp-lab`` command: :func:`main`, quiet when its reader goes away (``fardp-lab campaign status X |
    head``) instead of a BrokenPipeError traceback, as a Unix tool does."""
    try:
        return main()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python flushes stdout again at exit
        return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="fardp-lab", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("up", help="start API, worker and viewer on one machine")
    p.add_argument("--data-dir", help="database, broker and artifacts live here (default ./.lab)")
    p.add_argument("--host")
    p.add_argument("--port", type=int)
    p.add_argument("--viewer-port", type=int, help="the 3D viewer's port (default 8766, or FARDP_VIEWER_PORT)")
    p.add_argument("--no-worker", action="store_true")
    p.add_argument("--no-viewer", action="store_true")
    for name in ("migrate", "api", "worker", "viewer", "reap"):
        q = sub.add_parser(name)
        q.add_argument("--data-dir")
        if name == "worker":
            q.add_argument("--queues", help="comma-separated queues this worker serves, e.g. gpu or cpu,eval-pool "
                           "(default FARDP_WORKER_QUEUES, else FARDP_QUEUE)")
            q.add_argument("--concurrency", type=int, default=1, help="jobs run at once (default 1: one per GPU)")
    p = sub.add_parser("token", help="print a new API token for a user (created if new)")
    p.add_argument("name")
    p.add_argument("--role", choices=["viewer", "annotator", "admin"],
                   help="a new user's role (default viewer); for an existing user it must match, unless --set-role")
    p.add_argument("--set-role", action="store_true", help="change an existing user's role to --role")
    p.add_argument("--data-dir", help="the lab's data folder (default: FARDP_DATA_DIR, else ./.lab, as for up)")
    p = sub.add_parser("import-results", help="import a committed results file (benchmarks/results/*.json) as an "
                                              "experiment, or as its campaign where campaigns/ holds its spec")
    p.add_argument("file", help="a cell file (<task>/<row>.jsonl), a campaign folder, or its results .json")
    p.add_argument("--experiment", help="the experiment's name (default: the campaign's folder name); a file "
                   "imported under its own name becomes no campaign")
    p.add_argument("--spec", help="the campaign spec its cells must follow [campaigns/<results stem>.yaml, if any]")
    p.add_argument("--data-dir", help="the lab's data folder (default: FARDP_DATA_DIR, else ./.lab, as for up)")
    p.add_argument("--create", action="store_true", help="make a new lab in the data folder if there is none")
    p.add_argument("--rows", help="with a spec: import only these rows (comma-separated), e.g. the rows a later "
                   "campaign shares with the re-test's results file")
    p = sub.add_parser("campaign", help="submit a campaign spec, or show / pause / resume / export a campaign")
    p.add_argument("action", choices=["submit", "status", "tables", "verdicts", "export", "export-cells", "pause",
                                      "resume"],
                   help="export: every per-trial row as JSONL on stdout; export-cells: every finished cell as a "
                        "committable JSONL file under --out (<task>/<row>/train_seed_<k>/<block>.jsonl), and with "
                        "--weights each finished training's float16 weights (weights/<task>/<row>/train_seed_<k>/), "
                        "which a later lab imports with import-results DIR --spec SPEC")
    p.add_argument("target", help="submit: the spec file (campaigns/*.yaml); otherwise the campaign's name or id")
    p.add_argument("--json", action="store_true", help="status, verdicts: one JSON object; tables: one per cell")
    p.add_argument("--rows", help="submit: run only these rows now (comma-separated; a row sharing another's "
                   "training runs it too); the spec stays whole and a later submit without a scope runs the rest")
    p.add_argument("--tasks", help="submit: run only these tasks now (comma-separated)")
    p.add_argument("--train-seeds", help="submit: run only these training seeds now (comma-separated)")
    p.add_argument("--out", help="export-cells: the folder the cell files (and weights) go to")
    p.add_argument("--weights", action="store_true", help="export-cells: also each training's float16 weights")
    p.add_argument("--unfinished", action="store_true",
                   help="export-cells: also each unfinished training's run as it stands (its last checkpoint, "
                        "with optimiser and RNG state), under DIR/unfinished/, for the next lab to go on from "
                        "(stop the workers first: a graceful stop saves the current step)")
    p.add_argument("--data-dir")
    args = parser.parse_args(argv)
    if args.cmd == "campaign":
        return campaign(args)
    if args.cmd == "up":
        return up(args)
    if args.cmd == "token":
        return token(args)
    if args.cmd == "import-results":
        return import_results(args)
    settings = _settings(args)
    if args.cmd == "migrate":
        t = prepare(settings)
        if t:
            print(f"admin token (shown once): {t}")
        return 0
    if args.cmd == "reap":
        from backend.app import create_app
        from backend.worker.reaper import reap

        app = create_app(settings, run_reaper=False)
        print(reap(app.state.session_factory, settings, app.state.dispatcher))
        return 0
    if args.cmd == "worker" and args.queues:
        os.environ["FARDP_WORKER_QUEUES"] = args.queues  # the worker's presence rows and claims read it
        settings = _settings(args)
    cmd = _children(settings, True, True)[args.cmd]
    if args.cmd == "worker":
        cmd[cmd.index("-c") + 1] = str(max(1, args.concurrency))
    if args.cmd == "api":
        cmd[cmd.index("--host") + 1] = os.environ.get("FARDP_API_HOST", settings.api_host)
    os.execv(cmd[0], cmd)
    return 0


if __name__ == "__main__":
    raise SystemExit(console_main())
