"""What a client needs to build its forms: the valid tasks, methods, presets, stages and labels."""
from __future__ import annotations

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field

from backend.auth.models import ROLES
from backend.auth.deps import Viewer
from backend.deps import SettingsDep
from backend.presets import check_preset, preset_names
from fardp.records import FAILURE_CATEGORIES, LANES, OUTCOMES, SOURCES
from fardp.eval import tables as table_vocabulary
from fardp.policies.registry import DEFAULT_METHOD, method_names
from fardp.seeds import BLOCKS
from fardp.vocabulary.config_keys import NON_BEHAVIOURAL_KEYS
from fardp.vocabulary.runtime import CALIBRATION_FILE, DEFAULT_TAU
from fardp.vocabulary.stages import STAGE_ORDER, TRAINING_STAGES
from fardp.vocabulary.tasks import ALIASES, TASK_LABELS, TASK_NAMES

router = APIRouter(tags=["meta"])


class MethodInfo(BaseModel):
    label: str  # how a results table names it
    short_label: str  # how a sentence names it
    summary: str


class PaperTableInfo(BaseModel):
    id: str
    title: str
    rows: list[str]


class Vocabulary(BaseModel):
    tasks: list[str]
    methods: list[str]
    presets: list[str]
    stages: list[str]
    outcomes: list[str]
    failure_categories: list[str]
    lanes: list[str]
    sources: list[str]
    roles: list[str]
    seed_blocks: list[str] = Field(default_factory=list, description="the protocol's seed blocks (fardp.seeds)")
    task_aliases: dict[str, str] = Field(default_factory=dict, description="short name -> task (fardp.vocabulary.tasks)")
    task_labels: dict[str, str] = Field(default_factory=dict, description="task -> the tables' column label")
    training_stages: list[str] = Field(default_factory=list, description="the stages that train (fardp.vocabulary.stages)")
    default_tau: float = Field(DEFAULT_TAU, description="FA-RDP's τ when neither the run nor a flag sets one")
    calibration_file: str = Field(CALIBRATION_FILE, description="RUN/<this>: the τ `fardp calibrate --write` stores")
    non_behavioural_keys: list[str] = Field(default_factory=list,
                                            description="config keys the config key leaves out (fardp.vocabulary.config_keys)")
    default_method: str = Field(DEFAULT_METHOD, description="the method a form proposes first")
    method_info: dict[str, MethodInfo] = Field(default_factory=dict,
                                               description="per registered method: its labels and summary")
    variants: dict[str, dict] = Field(default_factory=dict, description="table rows that are a method under "
                                                                        "extra overrides (fardp.eval.tables)")
    paper_tables: list[PaperTableInfo] = Field(default_factory=list, description="the paper's tables and their rows")


@router.get("/meta", response_model=Vocabulary)
def vocabulary(_: Viewer):
    rows = table_vocabulary.vocabulary()
    return Vocabulary(tasks=list(TASK_NAMES), methods=method_names(), method_info=rows["methods"],
                      variants=rows["variants"], paper_tables=rows["tables"],
                      presets=preset_names(), stages=list(STAGE_ORDER),
                      outcomes=list(OUTCOMES), failure_categories=list(FAILURE_CATEGORIES), lanes=list(LANES),
                      sources=list(SOURCES), roles=list(ROLES), seed_blocks=list(BLOCKS),
                      task_aliases=dict(ALIASES), task_labels=dict(TASK_LABELS), training_stages=list(TRAINING_STAGES),
                      non_behavioural_keys=list(NON_BEHAVIOURAL_KEYS))


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict) and v:
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@router.get("/meta/config")
def config_keys(_: Viewer, settings: SettingsDep, preset: str = Query("tiny", max_length=200)):
    """Every overridable config key with its value in ``preset`` (what a launch form suggests)."""
    from backend.errors import AppError
    from fardp.config import ConfigError, to_dict
    from fardp.experiment import load_experiment

    preset = check_preset(preset, settings)
    try:
        resolved = to_dict(load_experiment(preset))
    except ConfigError as e:
        raise AppError(f"preset: {e}", 422, "preset") from None
    return {"preset": preset, "keys": _flatten(resolved)}
