from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import StreamingResponse

from backend.bounds import PathId
from backend.auth.deps import Annotator
from backend.deps import SessionDep, SettingsDep
from backend.errors import AppError
from backend.jobs import service as jobs
from backend.artifacts.store import ArtifactStore
from backend.artifacts import runfiles as sync
from backend.runfolder.tarball import plan, store_members, stream_tar_gz

router = APIRouter(tags=["jobs"])


class GzipStream(StreamingResponse):
    media_type = "application/gzip"


@router.get("/jobs/{job_id}/run.tar.gz", response_class=GzipStream,
            responses={200: {"description": "the run folder as a gzip-compressed tar, streamed",
                             "content": {"application/gzip": {"schema": {"type": "string", "format": "binary"}}}}})
def run_folder(job_id: PathId, session: SessionDep, settings: SettingsDep, _: Annotator):
    """The job's run folder (demos, stage outputs with every checkpoint, eval trials, DONE.json files) as
    ``job-<id>/...``. Annotator: it is the bulk download of everything the job wrote, which viewers read through
    the API one piece at a time. Read from the artifact store (each object checked against its sha256); a
    folder the store does not list is read from this machine's disk, where a symlink whose target leaves the folder is left out (``X-Left-Out`` counts them);
    404 when the job never ran or its folder is gone."""
    job = jobs.get(session, job_id)
    stored = sync.rows(session, job.id)
    if stored:  # the run as the artifact store holds it: also when the workers are other machines
        store = ArtifactStore.from_settings(settings)
        return GzipStream(stream_tar_gz(store_members(store, stored, f"job-{job.id}")), headers={
            "Content-Disposition": f'attachment; filename="job-{job.id}-run.tar.gz"', "X-Left-Out": "0"})
    # a run folder on this machine that the store does not list (a job that ran before the store kept run folders)
    jobs_root = (settings.resolved_artifact_root / "jobs").resolve()
    folder = settings.resolved_artifact_root / "jobs" / str(job.id) / "work"
    if not folder.is_dir():
        raise AppError(f"job {job_id}: its run folder is gone (or the job has not run yet)", 404)
    if folder.is_symlink() or jobs_root not in folder.resolve().parents:
        raise AppError(f"job {job_id}: its run folder leaves the artifact store; refused", 409)
    members, left_out = plan(folder, f"job-{job.id}")
    return GzipStream(stream_tar_gz(members), headers={
        "Content-Disposition": f'attachment; filename="job-{job.id}-run.tar.gz"', "X-Left-Out": str(len(left_out))})
