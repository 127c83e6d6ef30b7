"""Every domain's models, imported so that ``Base.metadata`` is complete (Alembic, tests)."""
from backend.annotations.models import Annotation
from backend.artifacts.models import Checkpoint, RunFile
from backend.auth.models import ApiToken, User, WebSession
from backend.campaigns.models import Campaign, CampaignNode, CarriedRun
from backend.db import Base
from backend.experiments.models import Experiment
from backend.jobs.models import Job, JobStage, WorkerBeat
from backend.trials.models import TraceChannel, Trial

__all__ = ["Annotation", "ApiToken", "Base", "Campaign", "CampaignNode", "CarriedRun", "Checkpoint", "Experiment", "Job", "JobStage",
           "RunFile", "TraceChannel", "Trial", "User", "WebSession", "WorkerBeat"]
