"""A campaign in the lab: a spec (``fardp.campaign.spec``) turned into a DAG of jobs, advanced as its jobs finish.

The nodes, each one job built on its source with ``from_job`` and queued on the lab's workers:

- ``demos/<task>``: the task's demos, once; every training of the task builds on it;
- ``train/<row>/<task>/<seed>``: one training per (owning row, task, training seed), all three stages (those a
  method lacks are skipped);
- ``distil/<row>/<task>/<seed>``: a row whose Stage 1 is another row's network (Consistency on FA-RDP's): its own
  distillation on that training;
- ``calibrate/<row>/<task>/<seed>/<tau>``: for a row with the run-time option τ, one evaluation per threshold on
  the calibration block (kept out of the campaign's experiment: no table pools them); the best success rate
  wins, ties to the larger high-frequency share (``fardp.commands.calibrate.best_row``);
- ``eval/<row>/<task>/<seed>/<block>/<first seed>+<n>``: the cell's evaluation; a row sharing a training
  (HF alone, HF-distilled alone) evaluates the owner's run.

Cells a campaign holds without a job of its own (imported: ``fardp-lab import-results``, e.g. the cells and networks
another lab exported with ``fardp-lab campaign export-cells``) count as run: such a cell is not evaluated again, a
training all of whose cells are held is not made, a task with nothing to train records no demos (:func:`coverage`).
A submission's ``scope`` (rows, tasks, training seeds) makes only that part's nodes now (:func:`in_scope`); the spec
stays whole, and a later submission with another scope, or none, makes the rest.

A node is created once its sources have succeeded, and never twice (its key is unique), so :func:`advance` can run
any number of times (the reaper runs it on every pass, ``fardp-lab campaign`` on every call): a paused campaign
creates nothing, a resumed or extended one only what it lacks. A later submission of the same name extends the
campaign (more trials, training seeds, rows, blocks or tasks) and is refused if it changes the protocol or a row
already made (``check_extension``): a row made under another protocol is never a cell of this campaign.
"""
from __future__ import annotations

import yaml
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.campaigns import carried
from backend.campaigns.models import Campaign, CampaignNode
from backend.db import utcnow
from backend.errors import AppError
from backend.experiments.models import Experiment
from backend.jobs import service as jobs
from backend.jobs.models import Job
from backend.jobs.schemas import JobCreate
from fardp.campaign.spec import CampaignSpec, parse_spec
from fardp.config import ConfigError, to_dict

# what a later submission may not change: the protocol every cell was made under
FROZEN = ("protocol", "preset", "overrides", "latency", "latency_profile", "calibration", "float16_rows",
          "equivalence_margin")
TRAIN_STAGES = ["stage1", "stage2", "stage3"]


def parse(text: str) -> CampaignSpec:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise AppError(f"spec: not YAML ({e})", 422, "spec") from None
    if not isinstance(data, dict):
        raise AppError("spec: a campaign spec is a mapping", 422, "spec")
    try:
        return parse_spec(data)
    except ConfigError as e:
        raise AppError(f"spec: {e}", 422, "spec") from None


def spec_of(camp: Campaign) -> CampaignSpec:
    return parse_spec(camp.spec)


def get(session: Session, name_or_id: str | int) -> Campaign:
    key = str(name_or_id)
    # an id is ASCII digits that fit a 64-bit column ('³'.isdigit() is true but int('³') fails; 5,000 digits
    # overflow the column): anything else is looked up as a name, which simply finds none
    as_id = key.isascii() and key.isdigit() and len(key) <= 18
    camp = session.get(Campaign, int(key)) if as_id else None
    camp = camp or session.scalar(select(Campaign).where(Campaign.name == str(name_or_id)))
    if camp is None:
        raise AppError(f"campaign: there is no campaign {name_or_id!r}", 404, "campaign")
    return camp


def check_extension(old: CampaignSpec, new: CampaignSpec) -> None:
    """Refuse (409, naming the key) a submission that would change what the campaign's cells were made under."""
    def refuse(key: str, why: str):
        raise AppError(f"spec: {key}: {why}; a campaign's protocol is frozen (submit another campaign)", 409, key)

    for key in FROZEN:
        if to_dict(getattr(old, key)) != to_dict(getattr(new, key)):
            refuse(key, f"was {to_dict(getattr(old, key))!r}, is {to_dict(getattr(new, key))!r}")
    for task in old.tasks:
        if task not in new.tasks:
            refuse("tasks", f"{task} is a task of the campaign")
        if old.task_overrides.get(task, []) != new.task_overrides.get(task, []):
            refuse(f"task_overrides.{task}", "the task's rows were made under another list")
        if to_dict(old.demos.get(task)) != to_dict(new.demos.get(task)):
            refuse(f"demos.{task}", "the task's rows were trained on these demos")
    for name, row in old.rows.items():
        if name not in new.rows:
            refuse(f"rows.{name}", "a row of the campaign")
        mine = new.rows[name]
        for key in ("method", "overrides", "shares"):
            if to_dict(getattr(row, key)) != to_dict(getattr(mine, key)):
                refuse(f"rows.{name}.{key}", "the row was made under another definition")
        if not set(old.seeds_of(name)) <= set(new.seeds_of(name)):
            refuse(f"rows.{name}.train_seeds", "training seeds can be added, not removed")
    for name, block in old.blocks.items():
        if name not in new.blocks:
            refuse(f"blocks.{name}", "a block of the campaign")
        if new.blocks[name].start != block.start or new.blocks[name].trials < block.trials:
            refuse(f"blocks.{name}", "more trials can be added, the first seed kept")


def check_scope(spec: CampaignSpec, scope: dict | None) -> dict | None:
    """A submission's scope, checked against the spec (422 naming the key): the rows, tasks and training seeds to
    run now, each a list of the spec's own; an empty or missing one means all. None: the whole campaign."""
    if not scope:
        return None
    out = {}
    known = {"rows": list(spec.rows), "tasks": list(spec.tasks),
             "train_seeds": sorted({s for r in spec.rows for s in spec.seeds_of(r)})}
    for key, values in scope.items():
        if key not in known:
            raise AppError(f"scope.{key}: not a part of a campaign (rows, tasks, train_seeds)", 422, f"scope.{key}")
        if not values:
            continue
        if not isinstance(values, list):
            raise AppError(f"scope.{key}: a list, not {type(values).__name__}", 422, f"scope.{key}")
        for v in values:
            if v not in known[key]:
                raise AppError(f"scope.{key}: {v!r} is not one of the spec's ({', '.join(map(str, known[key]))})",
                               422, f"scope.{key}")
        out[key] = list(values)
    return out or None


def in_scope(camp: Campaign, row: str | None = None, task: str | None = None, seed: int | None = None) -> bool:
    """Whether a part of the campaign is in its last submission's scope (a row sharing another's training is in
    it when it is named itself)."""
    scope = camp.scope or {}
    return ((row is None or not scope.get("rows") or row in scope["rows"])
            and (task is None or not scope.get("tasks") or task in scope["tasks"])
            and (seed is None or not scope.get("train_seeds") or seed in scope["train_seeds"]))


def submit(session: Session, text: str, user_id: int | None, dispatcher, settings,
           scope: dict | None = None) -> tuple[Campaign, list]:
    """Create the campaign (and its experiment), or extend the one of that name; then queue what can run. ``scope``
    (rows, tasks, training seeds) runs only that part now; the spec, and what the campaign's cells are, stay whole
    (a later submission without a scope goes on with the rest)."""
    spec = parse(text)
    scope = check_scope(spec, scope)
    camp = session.scalar(select(Campaign).where(Campaign.name == spec.name))
    if camp is None:
        exp = session.scalar(select(Experiment).where(Experiment.name == spec.name))
        if exp is None:
            exp = Experiment(name=spec.name, description=f"campaign {spec.name}: {spec.description}"[:2000],
                             created_by=user_id)
            session.add(exp)
            session.flush()
        camp = Campaign(name=spec.name, spec=to_dict(spec), spec_text=text, experiment_id=exp.id, status="running",
                        scope=scope, created_by=user_id, created_at=utcnow(), updated_at=utcnow())
        session.add(camp)
        session.flush()
    else:
        check_extension(spec_of(camp), spec)
        camp.spec, camp.spec_text, camp.scope, camp.updated_at = to_dict(spec), text, scope, utcnow()
        if camp.status in ("finished", "paused"):  # a submission is a request to run (an import leaves it paused)
            camp.status = "running"
    return camp, advance(session, camp, dispatcher, settings)


def nodes(session: Session, camp: Campaign) -> dict[str, CampaignNode]:
    return {n.key: n for n in session.scalars(select(CampaignNode).where(CampaignNode.campaign_id == camp.id))}


def _demo_overrides(spec: CampaignSpec, task: str) -> list[str]:
    d = spec.demos.get(task)
    if d is None:
        return []
    out = [f"demos.seed={d.seed}"]
    if d.episodes is not None:
        out.append(f"demos.episodes={d.episodes}")
    if d.dataset:
        out.append(f"demos.dataset={d.dataset}")
    return out


def training_overrides(spec: CampaignSpec, owner: str, task: str, seed: int) -> list[str]:
    """The overrides of the training ``owner`` runs on ``task`` with training seed ``seed`` (and of the
    distillations built on it): the row's, the task's demos, the seed."""
    return spec.overrides_of(owner, task) + _demo_overrides(spec, task) + [f"stage1.optim.seed={seed}"]


def demos_mismatch(spec: CampaignSpec, task: str, job: Job) -> str | None:
    """Why a task's finished demos job is not the demos the spec names (its ``demos.<task>.sha256``), or None.
    Every row of a table must train on the same demos: a recording that came out different (another commit of
    the demonstrator, another MuJoCo) would make cells that only look comparable, so nothing is built on it."""
    demos = spec.demos.get(task)
    want = demos.sha256 if demos is not None else ""
    if not want:
        return None
    got = stage_provenance(job, "demos").get("demos_sha256")
    if got == want:
        return None
    return (f"demos: the recorded demos' sha256 is {got or 'not recorded'}, not the spec's demos.{task}.sha256 "
            f"{want} (job {job.id}); nothing is trained on them")


def _tau_rows(spec: CampaignSpec) -> set[str]:
    """Rows calibrated for τ: those that train a method with the run-time option (FA-RDP and its variants)."""
    from fardp.policies.registry import runtime_options

    return {r for r, row in spec.rows.items() if not row.shares and "tau" in runtime_options(row.method)}


def best_tau(results: list[tuple[float, dict]]) -> float:
    from fardp.commands.calibrate import best_row

    rows = [{"tau": tau, "success_rate": r.get("success_rate", 0.0), "h_share": r.get("h_share", 0.0)}
            for tau, r in results]
    return float(best_row(rows)["tau"])


def stage_result(job: Job | None, stage: str) -> dict:
    """What a job's stage returned (its summary, e.g. an eval's success rate), {} where there is none."""
    st = next((st for st in (job.stages if job is not None else []) if st.name == stage), None)
    return dict(st.result or {}) if st is not None else {}


def stage_provenance(job: Job | None, stage: str) -> dict:
    """The provenance a job's stage recorded (its commit, the demos' sha256, threads), {} where there is none."""
    return dict(stage_result(job, stage).get("provenance") or {})


def advance(session: Session, camp: Campaign, dispatcher, settings) -> list[CampaignNode]:
    """Create every node whose sources have succeeded and that does not exist yet; returns the new ones."""
    if camp.status == "paused":
        return []
    spec = spec_of(camp)
    have = nodes(session, camp)
    job_of = {n.key: session.get(Job, n.job_id) if n.job_id is not None else None for n in have.values()}
    created: list[CampaignNode] = []

    def succeeded(key: str) -> Job | None:
        job = job_of.get(key)
        return job if job is not None and job.status == "succeeded" else None

    def make(key: str, kind: str, task: str, body: dict, row=None, seed=None, block=None, tau=None,
             in_experiment: bool = True) -> None:
        if key in have:
            return
        body = JobCreate(task=task, preset=spec.preset, experiment_id=camp.experiment_id if in_experiment else None,
                         **body)
        job = jobs.create(session, body, camp.created_by, dispatcher, settings)
        # read by the trials of the job (their row and training seed) and the experiment's grid view
        job.grid_cell = {"campaign": camp.id, "node": key, "row": row, "method": body.method, "task": task,
                         "train_seed": seed, "block": block, "override_set": None}
        if kind in carried.KINDS:  # a training another lab began goes on from its carried checkpoint
            carried.attach(session, camp, key, job,
                           stage_provenance(job_of.get(f"demos/{task}"), "demos").get("demos_sha256"))
        node = CampaignNode(campaign_id=camp.id, key=key, kind=kind, row=row, task=task, train_seed=seed,
                            block=block, tau=tau, job_id=job.id, created_at=utcnow())
        session.add(node)
        session.flush()
        have[key] = node
        job_of[key] = job
        created.append(node)

    tau_rows = _tau_rows(spec)
    covered = coverage(session, camp, spec, have)

    def needed(owner: str, task: str, seed: int) -> bool:
        """Whether a training still has a cell to make now: one of the rows on its run in the submission's scope
        lacks trials."""
        return in_scope(camp, None, task, seed) and any(
            covered(name, task, seed, b) < block.trials for name in spec.rows if spec.owner(name) == owner
            and seed in spec.seeds_of(name) and in_scope(camp, name) for b, block in spec.blocks.items())

    for task in spec.tasks:
        if not in_scope(camp, task=task):
            continue
        first = next(r for r in spec.rows if not spec.rows[r].shares)
        demos_key = f"demos/{task}"
        if demos_key not in have and not any(needed(r, task, s) for r in spec.rows if not spec.rows[r].shares
                                             for s in spec.seeds_of(r) if f"train/{r}/{task}/{s}" not in have):
            continue  # every cell of the task is imported: nothing to train
        make(demos_key, "demos", task, {"method": spec.rows[first].method, "stages": ["demos"],
                                        "overrides": spec.overrides_of(first, task) + _demo_overrides(spec, task)})
        demos = succeeded(demos_key)
        if demos is None or demos_mismatch(spec, task, demos):
            continue  # a task whose demos are not the spec's trains nothing (the status says why)
        for name, row in spec.rows.items():
            for seed in spec.seeds_of(name):
                train_over = training_overrides(spec, spec.owner(name), task, seed)
                train_key = f"train/{spec.owner(name)}/{task}/{seed}"
                if train_key not in have and not needed(spec.owner(name), task, seed):
                    continue  # its cells are imported (a finished training carried from another lab)
                if not row.shares:
                    make(train_key, "train", task, {"method": row.method, "stages": TRAIN_STAGES,
                                                    "overrides": train_over, "from_job": demos.id}, name, seed)
                trained = succeeded(train_key)
                if trained is None or not in_scope(camp, name, task, seed):
                    continue
                if all(covered(name, task, seed, b) >= block.trials for b, block in spec.blocks.items()):
                    continue  # the row's cells on this run are imported: no distillation, τ or eval of its own
                source = trained
                if row.shares and _stage1_of(row.method):  # Consistency: its own distillation on that Stage 1
                    distil_key = f"distil/{name}/{task}/{seed}"
                    make(distil_key, "distil", task, {"method": row.method, "stages": ["stage3"],
                                                      "overrides": train_over, "from_job": trained.id}, name, seed)
                    source = succeeded(distil_key)
                    if source is None:
                        continue
                # a float16 row (and a row evaluating its run as it stands) acts with the exported weights, as
                # its committed cells did; calibration too, so τ is chosen on the weights the cell runs with
                weights = (["eval.weights=float16"] if source is trained and spec.owner(name) in spec.float16_rows
                           else [])
                tau_over: list[str] = []
                if name in tau_rows:
                    cal = spec.calibration
                    done = []
                    for tau in cal.taus:
                        key = f"calibrate/{name}/{task}/{seed}/{tau:g}"
                        make(key, "calibrate", task, {"method": row.method, "stages": ["eval"], "from_job": trained.id,
                                                      "overrides": train_over + spec.eval_overrides() + weights + [
                                                          f"eval.seed_start={cal.start}", f"eval.trials={cal.trials}",
                                                          f"runtime.tau={tau}"]},
                             name, seed, "calibration", tau, in_experiment=False)
                        job = succeeded(key)
                        if job is not None:
                            done.append((tau, stage_result(job, "eval")))
                    if len(done) < len(cal.taus):
                        continue
                    tau_over = [f"runtime.tau={best_tau(done)}"]
                for block_name, block in spec.blocks.items():
                    done_n = covered(name, task, seed, block_name)
                    if done_n >= block.trials:
                        continue
                    start = block.start + done_n
                    n = block.trials - done_n
                    key = f"eval/{name}/{task}/{seed}/{block_name}/{start}+{n}"
                    make(key, "eval", task, {"method": row.method, "stages": ["eval"], "from_job": source.id,
                                             "overrides": train_over + spec.eval_overrides() + weights + tau_over + [
                                                 f"eval.seed_start={start}", f"eval.trials={n}"]},
                         name, seed, block_name)
    if not created and camp.status == "running" and _all_done(spec, have, job_of, covered):
        camp.status = "finished"
    camp.updated_at = utcnow()
    return created


def _stage1_of(method: str) -> str | None:
    from fardp.policies.registry import METHODS

    return METHODS[method].stage1_of


def coverage(session: Session, camp: Campaign, spec: CampaignSpec, have: dict[str, CampaignNode]):
    """``covered(row, task, train seed, block)``: the trials of a cell's block already run or on their way, by
    its eval nodes or by an import, counted from the block's first seed without a gap."""
    held = imported_seeds(session, camp)

    def covered(name: str, task: str, seed: int, block_name: str) -> int:
        seeds = held.get((name, task, seed), set()) | _node_seeds(have, name, task, seed, block_name)
        start, n = spec.blocks[block_name].start, 0
        while start + n in seeds:
            n += 1
        return n

    return covered


def missing_cells(session: Session, camp: Campaign) -> list:
    """The spec's cells that neither an eval node nor an import covers in full."""
    spec = spec_of(camp)
    covered = coverage(session, camp, spec, nodes(session, camp))
    return [c for c in spec.cells() if covered(c.row, c.task, c.train_seed, c.block) < spec.blocks[c.block].trials]


def _node_seeds(have: dict[str, CampaignNode], row: str, task: str, seed: int, block: str) -> set[int]:
    """The seeds of a cell's block that its eval nodes run (``.../<first seed>+<n>``; an extension adds the
    seeds after them)."""
    prefix = f"eval/{row}/{task}/{seed}/{block}/"
    out: set[int] = set()
    for k in have:
        if k.startswith(prefix):
            first, n = (int(x) for x in k[len(prefix):].split("+"))
            out.update(range(first, first + n))
    return out


def _all_done(spec: CampaignSpec, have: dict, job_of: dict, covered) -> bool:
    full = all(covered(c.row, c.task, c.train_seed, c.block) >= spec.blocks[c.block].trials for c in spec.cells())
    return full and all(job_of[k] is not None and job_of[k].status == "succeeded" for k in have)


def imported_seeds(session: Session, camp: Campaign) -> dict[tuple[str, str, int], set[int]]:
    """The seeds of each (row, task, training seed) whose trials the campaign's experiment holds without a job:
    cells an import brought (``fardp-lab import-results``), which the campaign does not run again."""
    from backend.trials.models import Trial

    out: dict[tuple[str, str, int], set[int]] = {}
    rows = session.execute(select(func.coalesce(Trial.row, Trial.method), Trial.task, Trial.train_seed, Trial.seed)
                           .where(Trial.experiment_id == camp.experiment_id, Trial.job_id.is_(None),
                                  Trial.seed.is_not(None), Trial.train_seed.is_not(None)))
    for row, task, tseed, seed in rows:
        out.setdefault((row, task, tseed), set()).add(seed)
    return out


def commit(session: Session) -> None:
    """Commit, then send the new jobs to the broker (outside a request, the callbacks a request would run;
    a send that fails leaves the job to the outbox, ``backend.jobs.dispatch.resend``)."""
    session.commit()
    for fn in session.info.pop("after_commit", []):
        fn()


def advance_all(session_factory, settings, dispatcher) -> int:
    """One pass over the running campaigns (the reaper's loop calls it); returns the jobs created."""
    n = 0
    with session_factory() as session:
        for camp in session.scalars(select(Campaign).where(Campaign.status == "running")).all():
            n += len(advance(session, camp, dispatcher, settings))
        commit(session)
    return n


def pause(session: Session, camp: Campaign) -> int:
    """No new job; queued ones are cancelled (running ones finish). Returns the jobs cancelled."""
    camp.status, camp.updated_at = "paused", utcnow()
    n = 0
    for node in nodes(session, camp).values():
        job = session.get(Job, node.job_id) if node.job_id else None
        if job is not None and job.status == "queued":
            jobs.cancel(session, job.id)
            n += 1
    return n


def resume(session: Session, camp: Campaign, dispatcher, settings) -> tuple[int, list]:
    """Requeue the campaign's cancelled, failed and lost jobs (finished stages are kept), then advance."""
    camp.status, camp.updated_at = "running", utcnow()
    n = 0
    for node in nodes(session, camp).values():
        job = session.get(Job, node.job_id) if node.job_id else None
        if job is not None and job.status in ("cancelled", "failed", "lost"):
            jobs.retry(session, job.id, dispatcher)
            n += 1
    session.flush()
    return n, advance(session, camp, dispatcher, settings)
