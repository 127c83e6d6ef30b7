from __future__ import annotations

from fastapi import APIRouter

from backend.bounds import PathId
from backend.auth.deps import Viewer
from backend.deps import SessionDep
from backend.lineage import service
from backend.lineage.schemas import JobLineage, TrialLineage

router = APIRouter(tags=["lineage"])


@router.get("/jobs/{job_id}/lineage", response_model=JobLineage)
def job_lineage(job_id: PathId, session: SessionDep, _: Viewer):
    """The job's stages, each with the commit it ran on and its checkpoints (sha256, parent), and the hash of
    the demo dataset it trained on."""
    return service.for_job(session, job_id)


@router.get("/trials/{trial_id}/lineage", response_model=TrialLineage)
def trial_lineage(trial_id: PathId, session: SessionDep, _: Viewer):
    """trial → job → stages → checkpoints → demo dataset hash → commit."""
    return service.for_trial(session, trial_id)
