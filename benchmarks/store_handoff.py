"""The artifact store's cost (issue 40): the time to hand a 10 MB checkpoint from one worker to another through
the store, and the wall time of a tiny pipeline job with its run folder kept in an S3 store against the
embedded default (a folder store on the same disk).

The S3 store is moto's ``ThreadedMotoServer`` (the S3 wire protocol over loopback HTTP, as a MinIO on the LAN would
be reached, minus the network), by default in a process of its own as a MinIO would be (``--s3-server thread``
runs it in this process, where its request handling shares this interpreter's lock with the pipeline). The
handoff is what a resume on another machine does: one worker puts the object (``ArtifactStore.put_file``), the
other fetches it into its scratch with the sha256 check (``ArtifactStore.fetch``). The pipeline is the real tiny
one (demos -> stage1 -> stage2 -> stage3 -> eval) run in-process by the worker's runner, each run in a fresh
database and a fresh store prefix. After a discarded warm-up run of each (imports, caches), the two stores
alternate in ABBA order over ``--rounds`` rounds (folder, S3 in even rounds; S3, folder in odd ones), so a drift of the
machine's load over the run falls on both; on a shared machine the figure that counts is the median of the
per-round paired ratios (``s3_overhead_paired``), beside the ratio of the two medians.

    python benchmarks/store_handoff.py [--rounds 4] [--handoffs 5] [--s3-server process|thread]

Prints one JSON line: every run's wall time, the per-round ratios, the load average before and after, and the
median time a run spent in its pushes (``push_*_s``: the store's own share of the wall time; the difference over
the folder store's median wall time is ``push_overhead_of_wall``), the CPU seconds of this process per run
(``cpu_*_s``) and the S3 server's per S3 run (``server_cpu_per_s3_run_s``: on a loaded machine the server's
work competes with the pipeline for the same cores, which a store on another machine would not), and the medians
of the per-round CPU ratios, the worker's alone (``cpu_overhead_paired``) and with the server's
(``cpu_overhead_with_server_paired``).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
for k, v in {"AWS_ACCESS_KEY_ID": "bench", "AWS_SECRET_ACCESS_KEY": "bench", "AWS_DEFAULT_REGION": "us-east-1"}.items():
    os.environ.setdefault(k, v)

SERVE = ("import logging, sys; logging.getLogger('werkzeug').setLevel(logging.ERROR); "
         "from moto.server import ThreadedMotoServer; "
         "s = ThreadedMotoServer(ip_address='127.0.0.1', port=0, verbose=False); s.start(); "
         "print(s.get_host_and_port()[1], flush=True); sys.stdin.read(); s.stop()")


class S3Server:
    """moto's S3 server in a child process (``process``: it ends when our end of its stdin closes) or a thread."""

    def __init__(self, where: str):
        import boto3

        self.proc = self.server = None
        if where == "process":
            self.proc = subprocess.Popen([sys.executable, "-c", SERVE], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True)
            port = int(self.proc.stdout.readline())
        else:
            import logging

            logging.getLogger("werkzeug").setLevel(logging.ERROR)  # moto's per-request lines
            from moto.server import ThreadedMotoServer

            self.server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
            self.server.start()
            port = self.server.get_host_and_port()[1]
        self.endpoint = f"http://127.0.0.1:{port}"
        self.bucket = f"bench-{uuid.uuid4().hex[:8]}"
        boto3.client("s3", endpoint_url=self.endpoint).create_bucket(Bucket=self.bucket)

    def cpu_s(self) -> float:
        """CPU seconds the server process has used (user + system; 0 for a thread: it is this process's)."""
        if self.proc is None:
            return 0.0
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return float("nan")
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.stdin.close()
            self.proc.wait(30)
        else:
            self.server.stop()


def loadavg() -> list[float]:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return []


def handoff(store, tmp: Path, n: int) -> list[float]:
    """Seconds from 'worker A has the checkpoint on its disk' to 'worker B has it, checked, on its disk'."""
    times = []
    for i in range(n):
        src = tmp / f"a-{i}" / "stage1.pt"
        src.parent.mkdir(parents=True)
        src.write_bytes(os.urandom(10 * 1024 * 1024))  # fresh bytes: a new object each time
        t0 = time.perf_counter()
        key, sha, _ = store.put_file(src, prefix="checkpoints")
        store.fetch(key, sha, tmp / f"b-{i}" / "stage1.pt")
        times.append(time.perf_counter() - t0)
    return times


PUSH_S = [0.0]  # seconds the runs spent storing their run folders (RunFolderSync.upload), summed


def time_pushes() -> None:
    """Count the time inside ``RunFolderSync.upload`` (every push's uploads), to say how much of a run's wall time
    the store itself takes: a figure far less noisy than the wall times on a shared machine."""
    from backend.artifacts.runfiles import RunFolderSync

    real = RunFolderSync.upload

    def upload(self, *a, **kw):
        t0 = time.perf_counter()
        try:
            return real(self, *a, **kw)
        finally:
            PUSH_S[0] += time.perf_counter() - t0

    RunFolderSync.upload = upload


def pipeline_job(tmp: Path, artifact_url: str | None, endpoint: str | None) -> tuple[float, str]:
    from sqlalchemy.orm import Session

    from backend.db import make_engine
    from backend.jobs import service
    from backend.jobs.dispatch import NullDispatcher
    from backend.jobs.schemas import JobCreate
    from backend.migrate import upgrade
    from backend.settings import Settings
    from backend.worker.runner import run_job_attempt
    from fardp.vocabulary.tasks import BUTTON_PRESS

    tmp.mkdir(parents=True)
    db = f"sqlite:///{tmp / 'lab.sqlite'}"
    upgrade(db)
    # the folder store is the embedded default (the run folder under the store's root); an S3 worker has a scratch
    settings = Settings(data_dir=tmp / "lab", database_url=db, artifact_url=artifact_url,
                        artifact_endpoint_url=endpoint, scratch_dir=tmp / "scratch" if artifact_url else None,
                        progress_flush_s=0.5)
    engine = make_engine(db)
    with Session(engine) as s:
        job = service.create(s, JobCreate(task=BUTTON_PRESS, method="fardp", preset="tiny"), None,
                             NullDispatcher(), settings)
        s.commit()
        job_id = job.id
    engine.dispose()
    t0 = time.perf_counter()
    status = run_job_attempt(settings, job_id, 1)
    return time.perf_counter() - t0, status


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=4, help="rounds of one tiny pipeline run per store (ABBA order)")
    ap.add_argument("--handoffs", type=int, default=5, help="10 MB handoffs timed per store")
    ap.add_argument("--warmup", type=int, default=1, help="runs of each store before the rounds, not counted")
    ap.add_argument("--s3-server", choices=("process", "thread"), default="process")
    args = ap.parse_args()
    from backend.artifacts.store import ArtifactStore

    s3 = S3Server(args.s3_server)
    out: dict = {"benchmark": "store_handoff", "checkpoint_mb": 10, "s3_server": args.s3_server,
                 "rounds": args.rounds, "loadavg_before": loadavg()}
    try:
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            for name, store in (("folder", ArtifactStore(str(tmp / "folder-store"))),
                                ("s3", ArtifactStore(f"s3://{s3.bucket}/handoff", s3.endpoint))):
                times = handoff(store, tmp / f"handoff-{name}", args.handoffs)
                out[f"handoff_10mb_{name}_s"] = round(statistics.median(times), 4)

            time_pushes()
            pushes: dict[str, list[float]] = {"folder": [], "s3": []}
            cpu: dict[str, list[float]] = {"folder": [], "s3": []}  # this process's CPU seconds per run
            server_cpu: list[float] = []  # the S3 server's, per S3 run

            def run(name: str, tag: str) -> float:
                url, endpoint = (f"s3://{s3.bucket}/{tag}", s3.endpoint) if name == "s3" else (None, None)
                PUSH_S[0] = 0.0
                c0, sc0 = time.process_time(), s3.cpu_s()
                wall, status = pipeline_job(tmp / f"run-{tag}", url, endpoint)
                if status != "succeeded":
                    raise SystemExit(f"the tiny pipeline ({name} store) ended {status}")
                pushes[name].append(PUSH_S[0])
                cpu[name].append(time.process_time() - c0)
                if name == "s3":
                    server_cpu.append(s3.cpu_s() - sc0)
                return wall

            # both stores warm (imports, the S3 client): a worker process that runs many jobs pays them once
            out["warmup_s"] = [round(run(name, f"warmup-{name}-{i}"), 2) for i in range(args.warmup)
                               for name in ("folder", "s3")]
            for d in (pushes, cpu):
                d["folder"].clear()
                d["s3"].clear()
            server_cpu.clear()
            runs: dict[str, list[float]] = {"folder": [], "s3": []}
            for r in range(args.rounds):
                for name in (("folder", "s3") if r % 2 == 0 else ("s3", "folder")):
                    runs[name].append(run(name, f"{name}-{r}"))
            ratios = [b / a for a, b in zip(runs["folder"], runs["s3"])]
            folder, s3_wall = statistics.median(runs["folder"]), statistics.median(runs["s3"])
            paired = statistics.median(ratios) - 1
            out.update(tiny_pipeline_folder_s=round(folder, 2), tiny_pipeline_s3_s=round(s3_wall, 2),
                       tiny_pipeline_folder_runs_s=[round(x, 2) for x in runs["folder"]],
                       tiny_pipeline_s3_runs_s=[round(x, 2) for x in runs["s3"]],
                       paired_ratios=[round(x, 4) for x in ratios],
                       s3_overhead_paired=round(paired, 4), s3_overhead_of_medians=round(s3_wall / folder - 1, 4),
                       target_overhead=0.10, within_target=bool(paired <= 0.10),
                       push_folder_s=round(statistics.median(pushes["folder"]), 3),
                       push_s3_s=round(statistics.median(pushes["s3"]), 3),
                       push_overhead_of_wall=round((statistics.median(pushes["s3"])
                                                    - statistics.median(pushes["folder"])) / folder, 4),
                       cpu_folder_s=round(statistics.median(cpu["folder"]), 2),
                       cpu_s3_s=round(statistics.median(cpu["s3"]), 2),
                       server_cpu_per_s3_run_s=round(statistics.median(server_cpu), 2) if server_cpu else None,
                       # CPU seconds are far less sensitive to the other processes on the cores than wall time
                       cpu_overhead_paired=round(statistics.median(
                           b / a for a, b in zip(cpu["folder"], cpu["s3"])) - 1, 4),
                       cpu_overhead_with_server_paired=round(statistics.median(
                           (b + c) / a for a, b, c in zip(cpu["folder"], cpu["s3"], server_cpu)) - 1, 4)
                       if server_cpu else None)
    finally:
        s3.stop()
    out["loadavg_after"] = loadavg()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
