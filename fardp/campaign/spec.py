"""A campaign spec: the frozen protocol of a set of table cells, as a typed YAML file.

A spec names the tasks; the rows (a registered method, or a named variant = a method with extra overrides, each
with its display label, its training seeds, and the row whose training it shares); the preset, the shared
overrides and the per-task overrides; each task's demo set (generated with a seed, or a dataset with its
sha256); the seed blocks the cells are evaluated on with the trials per cell; the latency model; the τ
calibration (on the calibration block only); and the equivalence margin of the TOST claims. Every error names
the key it is about (``rows.fardp_eq3.method: ...``).

A row shares another row's training where the method registry says so: HF alone and HF-distilled alone evaluate
FA-RDP's run (``evaluates_run_of``), Consistency distils FA-RDP's Stage 1 (``stage1_of``). A sharing row names
the row it shares (``shares``), which must run that method, and has that row's training seeds.

    spec = load_spec("campaigns/retest_v4.yaml")
    for cell in spec.cells():   # one per (row, task, training seed, block)
        cfg = spec.config(cell.row, cell.task, cell.train_seed)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fardp.config import ConfigError, from_dict, load_yaml, parse_override, to_dict
from fardp.eval.tables import label as default_label
from fardp.vocabulary.tasks import TASK_NAMES
from fardp.seeds import BLOCKS, CALIBRATION

PROTOCOLS = ("v2",)
LATENCY_MODELS = ("profile", "measured")
EVAL_BLOCKS = ("final", "confirmation")  # the blocks cells are reported on; nothing is chosen there


@dataclass
class RowSpec:
    method: str  # a registered method (fardp.policies.registry)
    overrides: list[str] = field(default_factory=list)  # a variant's extra overrides, after the task's
    label: str = ""  # display label ("": the project's label of the row name, fardp.eval.tables)
    shares: str = ""  # the row whose training this row evaluates or distils ("" : its own training)
    train_seeds: list[int] | None = None  # training seeds (replicates); None: the spec's train_seeds


@dataclass
class DemoSpec:
    """A task's demos: recorded by the scripted demonstrator with ``seed`` (and the config's demos.*), or an
    episode dataset at ``dataset``. ``sha256`` (fardp.data.episodes.dataset_hash) is required for a dataset and,
    for generated demos, checked once they are recorded where given."""

    seed: int = 0
    episodes: int | None = None  # None: the preset's demos.episodes
    dataset: str = ""
    sha256: str = ""


@dataclass
class BlockSpec:
    start: int
    trials: int


@dataclass
class CalibrationSpec:
    """τ of each row whose method has the run-time option ``tau``: swept over ``taus`` on ``trials`` seeds of the
    calibration block from its first, the best success rate wins (ties: the larger share of high-frequency
    steps, ``fardp.commands.calibrate.best_row``). Nothing else is calibrated, and never on a reporting block."""

    taus: list[float] = field(default_factory=lambda: [1.5, 2.5, 3.5, 5.0, 8.0])
    trials: int = 60
    start: int = CALIBRATION.start
    rule: str = "best_success_then_h_share"


@dataclass
class CampaignSpec:
    name: str
    protocol: str
    preset: str
    tasks: list[str]
    rows: dict[str, RowSpec]
    blocks: dict[str, BlockSpec]
    overrides: list[str] = field(default_factory=list)
    task_overrides: dict[str, list[str]] = field(default_factory=dict)
    demos: dict[str, DemoSpec] = field(default_factory=dict)
    train_seeds: list[int] = field(default_factory=lambda: [0])
    latency: str = "profile"
    latency_profile: str = ""  # eval.latency_profile ("": the committed benchmarks/results/latency_profile.json)
    calibration: CalibrationSpec = field(default_factory=CalibrationSpec)
    # rows evaluated from their float16 weights export (what is committed), not from the run's checkpoints; a row
    # that shares one of these rows' training is evaluated from that export too
    float16_rows: list[str] = field(default_factory=list)
    # TOST margin of the equivalence verdicts, a fraction (0.10 = +-10 points), declared before the run; None: none
    # declared, and no claim of the campaign is called equivalent by TOST (fardp.eval.verdicts)
    equivalence_margin: float | None = None
    description: str = ""

    # ---- what the spec resolves to -------------------------------------------------------------------------
    def row(self, name: str) -> RowSpec:
        return self.rows[name]

    def label(self, name: str) -> str:
        return self.rows[name].label or default_label(name)

    def seeds_of(self, name: str) -> list[int]:
        """A row's training seeds: a sharing row has those of the row it shares."""
        r = self.rows[name]
        if r.shares:
            return self.seeds_of(r.shares)
        return list(r.train_seeds if r.train_seeds is not None else self.train_seeds)

    def owner(self, name: str) -> str:
        """The row whose training a row uses (itself, or the row it shares, followed to its end)."""
        r = self.rows[name]
        return self.owner(r.shares) if r.shares else name

    def overrides_of(self, name: str, task: str) -> list[str]:
        """A row's overrides on a task: the spec's list, then the task's, then the row's (each later one wins),
        protocol v2's order. A sharing row has the overrides of the training it uses."""
        return list(self.overrides) + list(self.task_overrides.get(task, [])) + list(self.rows[name].overrides)

    def config(self, name: str, task: str, train_seed: int | None = None):
        """The resolved experiment config a cell trains under (``stage1.optim.seed`` the training seed, where
        given): what the committed re-test's cells store in their JSONL header."""
        from fardp.experiment import load_experiment

        extra = [] if train_seed is None else [f"stage1.optim.seed={int(train_seed)}"]
        return load_experiment(self.preset, self.overrides_of(name, task) + extra)

    def eval_overrides(self) -> list[str]:
        """What an evaluation of the spec's cells adds: its latency model (and profile)."""
        return [f"eval.latency={self.latency}"] + ([f"eval.latency_profile={self.latency_profile}"]
                                                   if self.latency_profile else [])

    def block_seeds(self, block: str) -> list[int]:
        b = self.blocks[block]
        return BLOCKS[block].seeds(b.trials, b.start)

    def cells(self) -> list["Cell"]:
        """Every cell: (row, task, training seed, block), in the spec's row order."""
        return [Cell(r, t, s, b) for r in self.rows for t in self.tasks for s in self.seeds_of(r) for b in self.blocks]

    def trainings(self) -> list[tuple[str, str, int]]:
        """One training per (owning row, task, training seed): what the sharing rows evaluate or distil."""
        return [(r, t, s) for r in self.rows if not self.rows[r].shares for t in self.tasks for s in self.seeds_of(r)]

    def to_dict(self) -> dict:
        return to_dict(self)


@dataclass(frozen=True)
class Cell:
    row: str
    task: str
    train_seed: int
    block: str


def load_spec(path: str | Path) -> CampaignSpec:
    """A campaign spec from YAML, validated; a ConfigError names the key at fault."""
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a campaign spec is a mapping")
    return parse_spec(data)


def parse_spec(data: dict) -> CampaignSpec:
    spec = from_dict(CampaignSpec, data)
    validate(spec)
    return spec


def _fail(key: str, message: str):
    raise ConfigError(f"{key}: {message}")


def validate(spec: CampaignSpec) -> None:
    from fardp.policies.registry import METHODS

    if spec.protocol not in PROTOCOLS:
        _fail("protocol", f"{spec.protocol!r} is not one of {list(PROTOCOLS)}")
    if spec.latency not in LATENCY_MODELS:
        _fail("latency", f"{spec.latency!r} is not one of {list(LATENCY_MODELS)} (tables are charged from the "
                         "committed profile; measured is for development)")
    if not spec.tasks:
        _fail("tasks", "name at least one task")
    for i, task in enumerate(spec.tasks):
        if task not in TASK_NAMES:
            _fail(f"tasks[{i}]", f"unknown task {task!r}; tasks: {', '.join(TASK_NAMES)}")
    if len(set(spec.tasks)) != len(spec.tasks):
        _fail("tasks", "a task is named twice")
    for task in spec.task_overrides:
        if task not in spec.tasks:
            _fail(f"task_overrides.{task}", f"not one of the spec's tasks ({', '.join(spec.tasks)})")
    for task, demo in spec.demos.items():
        if task not in spec.tasks:
            _fail(f"demos.{task}", f"not one of the spec's tasks ({', '.join(spec.tasks)})")
        if demo.dataset and not demo.sha256:
            _fail(f"demos.{task}.sha256", "a dataset is named by its sha256 (fardp.data.episodes.dataset_hash)")
        if demo.sha256 and (len(demo.sha256) != 64 or any(c not in "0123456789abcdef" for c in demo.sha256)):
            _fail(f"demos.{task}.sha256", "64 lowercase hex digits")
        if demo.episodes is not None and demo.episodes < 1:
            _fail(f"demos.{task}.episodes", "at least 1")
    _check_overrides("overrides", spec.overrides)
    for task, overrides in spec.task_overrides.items():
        _check_overrides(f"task_overrides.{task}", overrides)
    if not spec.rows:
        _fail("rows", "name at least one row")
    for name, row in spec.rows.items():
        key = f"rows.{name}"
        if row.method not in METHODS:
            _fail(f"{key}.method", f"{row.method!r} is not a registered method ({', '.join(sorted(METHODS))})")
        _check_overrides(f"{key}.overrides", row.overrides)
        m = METHODS[row.method]
        needs = m.evaluates_run_of or m.stage1_of
        if row.shares:
            if row.shares not in spec.rows or row.shares == name:
                _fail(f"{key}.shares", f"{row.shares!r} is not another row of the spec")
            if spec.rows[row.shares].shares:
                _fail(f"{key}.shares", f"{row.shares!r} shares a training itself: name the row that trains")
            if not needs:
                _fail(f"{key}.shares", f"the method {row.method} trains its own run (the registry names no run it "
                                       "evaluates or starts from)")
            if spec.rows[row.shares].method != needs:
                _fail(f"{key}.shares", f"{row.method} builds on a {needs} run, and {row.shares!r} runs "
                                       f"{spec.rows[row.shares].method}")
            if row.train_seeds is not None:
                _fail(f"{key}.train_seeds", f"a sharing row has the training seeds of {row.shares!r}")
            if row.overrides:
                _fail(f"{key}.overrides", f"a sharing row trains nothing: its overrides would not be those of the "
                                          f"{row.shares!r} run it uses")
        elif m.evaluates_run_of:
            _fail(f"{key}.shares", f"{row.method} is evaluated from a {m.evaluates_run_of} run: name the row")
        seeds = row.train_seeds if row.train_seeds is not None else spec.train_seeds
        _check_seeds(f"{key}.train_seeds" if row.train_seeds is not None else "train_seeds", seeds)
    if not spec.blocks:
        _fail("blocks", f"name at least one of {list(EVAL_BLOCKS)}")
    for name, block in spec.blocks.items():
        if name not in EVAL_BLOCKS:
            _fail(f"blocks.{name}", f"cells are reported on {' or '.join(EVAL_BLOCKS)} only")
        if block.trials < 1:
            _fail(f"blocks.{name}.trials", "at least 1")
        try:
            BLOCKS[name].seeds(block.trials, block.start)
        except ValueError as e:
            _fail(f"blocks.{name}", str(e))
    cal = spec.calibration
    if not cal.taus or any(t <= 0 for t in cal.taus):
        _fail("calibration.taus", "one or more thresholds > 0")
    if cal.rule != "best_success_then_h_share":
        _fail("calibration.rule", "the one rule is best_success_then_h_share (fardp.commands.calibrate.best_row)")
    try:
        CALIBRATION.seeds(cal.trials, cal.start)
    except ValueError as e:
        _fail("calibration", f"τ is calibrated on the calibration block only: {e}")
    for i, name in enumerate(spec.float16_rows):
        if name not in spec.rows or spec.rows[name].shares:
            _fail(f"float16_rows[{i}]", f"{name!r} is not a row of the spec that trains its own run")
    if spec.equivalence_margin is not None and (isinstance(spec.equivalence_margin, bool)
                                                 or not 0 < spec.equivalence_margin < 1):
        _fail("equivalence_margin", "a fraction between 0 and 1 (0.10 = +-10 points)")
    for name in spec.rows:  # every cell resolves to a valid config (unknown override keys name themselves)
        for task in spec.tasks:
            try:
                spec.config(name, task)
            except ConfigError as e:
                _fail(f"rows.{name} on {task}", str(e))


def _check_overrides(key: str, overrides: list[str]) -> None:
    for i, text in enumerate(overrides):
        try:
            parse_override(text)
        except ConfigError as e:
            _fail(f"{key}[{i}]", str(e))
        if text.split("=", 1)[0].strip() in ("stage1.optim.seed", "eval.latency", "eval.seed_start", "eval.trials"):
            _fail(f"{key}[{i}]", f"{text.split('=', 1)[0]} is set by the spec (train_seeds, latency, blocks)")


def _check_seeds(key: str, seeds: list[int]) -> None:
    if not seeds:
        _fail(key, "at least one training seed")
    if len(set(seeds)) != len(seeds):
        _fail(key, "a training seed is named twice")
