"""The artifact store's cost (issue 40): the time to hand a 10 MB checkpoint from one worker to another through
the store, and the wall time of a tiny pipeline job with its run folder kept in an S3 store against the
embedded default (a folder store on the same disk).

The S3 store is moto's ``ThreadedMotoServer`` in this process (the S3 wire protocol over loopback HTTP, as a
MinIO on the LAN would be reached, minus the network). The handoff is what a resume on another machine does:
one worker puts the object (``ArtifactStore.put_file``), the other fetches it into its scratch with the sha256
check (``ArtifactStore.fetch``). The pipeline is the real tiny one (demos -> stage1 -> stage2 -> stage3 -> eval)
run in-process by the worker's runner, once per store, alternating (folder first) for ``--rounds`` rounds.

    python benchmarks/store_handoff.py [--rounds 1] [--handoffs 5]

Prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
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


def s3_server():
    import logging

    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # moto's per-request lines
    import boto3
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    endpoint = f"http://{host}:{port}"
    bucket = f"bench-{uuid.uuid4().hex[:8]}"
    boto3.client("s3", endpoint_url=endpoint).create_bucket(Bucket=bucket)
    return server, endpoint, bucket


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
    settings = Settings(data_dir=tmp / "lab", database_url=db, artifact_url=artifact_url,
                        artifact_endpoint_url=endpoint, scratch_dir=tmp / "scratch", progress_flush_s=0.5)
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
    ap.add_argument("--rounds", type=int, default=1, help="tiny pipeline runs per store")
    ap.add_argument("--handoffs", type=int, default=5, help="10 MB handoffs timed per store")
    args = ap.parse_args()
    from backend.artifacts.store import ArtifactStore

    server, endpoint, bucket = s3_server()
    url = f"s3://{bucket}/artifacts"
    out: dict = {"benchmark": "store_handoff", "checkpoint_mb": 10}
    try:
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            for name, store in (("folder", ArtifactStore(str(tmp / "folder-store"))),
                                ("s3", ArtifactStore(url, endpoint))):
                times = handoff(store, tmp / f"handoff-{name}", args.handoffs)
                out[f"handoff_10mb_{name}_s"] = round(statistics.median(times), 4)
            runs: dict[str, list[float]] = {"folder": [], "s3": []}
            for r in range(args.rounds):
                for name in ("folder", "s3"):
                    wall, status = pipeline_job(tmp / f"run-{name}-{r}", url if name == "s3" else None,
                                                endpoint if name == "s3" else None)
                    if status != "succeeded":
                        raise SystemExit(f"the tiny pipeline ({name} store) ended {status}")
                    runs[name].append(wall)
            folder, s3 = statistics.median(runs["folder"]), statistics.median(runs["s3"])
            out.update(tiny_pipeline_folder_s=round(folder, 2), tiny_pipeline_s3_s=round(s3, 2),
                       s3_overhead=round(s3 / folder - 1, 4), target_overhead=0.10, rounds=args.rounds,
                       within_target=bool(s3 / folder - 1 <= 0.10))
    finally:
        server.stop()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
