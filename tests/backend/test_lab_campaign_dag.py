"""Issue 41: a campaign spec becomes a DAG of lab jobs, each built on its sources with from_job: demos once per
task, one training per (owning row, task, training seed), the τ calibration on the calibration block, one eval per
cell; a sharing row evaluates its owner's run. Nodes appear as their sources succeed (here finished by hand, so the
test runs no training), never twice; extending a finished campaign creates only the new jobs; a change of
protocol is refused; pause stops new jobs, resume requeues."""
from __future__ import annotations

import textwrap

import pytest
from sqlalchemy import select

from backend.campaigns import report, service
from backend.campaigns.models import CampaignNode
from backend.errors import AppError
from backend.jobs.models import Job
from lab_helpers import Lab, trial

SPEC = textwrap.dedent("""
    name: tiny
    protocol: v2
    preset: tiny
    tasks: [dual_button_press, dual_switch_toggle]
    overrides: [demos.episodes=4]
    rows:
      fardp: {method: fardp}
      hf_alone: {method: hf_alone, shares: fardp}
      fardp_eq3: {method: fardp, overrides: [model.diffusion.loss_weighting=eps]}
    train_seeds: [0, 1]
    blocks:
      final: {start: 30000, trials: 10}
    calibration: {taus: [2.5, 3.5], trials: 4}
""")


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path)


def _finish(lab, keys_prefix=("",), rates=None):
    """Mark the campaign's unfinished jobs succeeded (their eval stage with a success rate, for the τ rule)."""
    with lab.app.state.session_factory() as s:
        for node in s.scalars(select(CampaignNode)):
            job = s.get(Job, node.job_id)
            if job.status not in ("queued", "running") or not node.key.startswith(keys_prefix):
                continue
            job.status, job.workdir = "succeeded", f"/tmp/job{job.id}"
            for st in job.stages:
                if st.status == "pending":
                    st.status = "succeeded"
                    if st.name == "eval":
                        st.result = {"success_rate": (rates or {}).get(node.tau, 0.5), "h_share": 0.5}
        s.commit()


def _advance(lab) -> list[str]:
    with lab.app.state.session_factory() as s:
        camp = service.get(s, "tiny")
        keys = [n.key for n in service.advance(s, camp, lab.dispatcher, lab.settings)]
        s.commit()
    return keys


def _job(lab, key) -> Job:
    with lab.app.state.session_factory() as s:
        node = s.scalar(select(CampaignNode).where(CampaignNode.key == key))
        job = s.get(Job, node.job_id)
        s.expunge(job)
        return job


def test_a_spec_becomes_jobs_on_their_sources_and_extends_without_redoing(lab):
    with lab.app.state.session_factory() as s:
        camp, created = service.submit(s, SPEC, None, lab.dispatcher, lab.settings)
        s.commit()
    assert [n.key for n in created] == ["demos/dual_button_press", "demos/dual_switch_toggle"]
    assert _advance(lab) == []  # nothing new until the demos are done
    _finish(lab)
    trains = _advance(lab)
    assert sorted(trains) == sorted(f"train/{r}/{t}/{s}" for r in ("fardp", "fardp_eq3")
                                    for t in ("dual_button_press", "dual_switch_toggle") for s in (0, 1))
    eq3 = _job(lab, "train/fardp_eq3/dual_switch_toggle/1")
    demos = _job(lab, "demos/dual_switch_toggle")
    assert eq3.from_job_id == demos.id and eq3.method == "fardp"  # a variant trains its own run of its method
    assert eq3.config["model"]["diffusion"]["loss_weighting"] == "eps" and eq3.config["stage1"]["optim"]["seed"] == 1
    _finish(lab)
    nxt = _advance(lab)
    # HF alone evaluates FA-RDP's runs at once; FA-RDP's rows first calibrate τ, out of the campaign's experiment
    assert sorted(k for k in nxt if k.startswith("eval/")) == sorted(
        f"eval/hf_alone/{t}/{s}/final/30000+10" for t in ("dual_button_press", "dual_switch_toggle") for s in (0, 1))
    hf = _job(lab, "eval/hf_alone/dual_button_press/0/final/30000+10")
    assert hf.method == "hf_alone" and hf.from_job_id == _job(lab, "train/fardp/dual_button_press/0").id
    assert hf.config["eval"]["seed_start"] == 30000 and hf.config["eval"]["trials"] == 10
    assert hf.grid_cell["row"] == "hf_alone" and hf.grid_cell["train_seed"] == 0
    cal = _job(lab, "calibrate/fardp/dual_button_press/0/2.5")
    assert cal.experiment_id is None and cal.config["eval"]["seed_start"] == 20000 and cal.config["runtime"]["tau"] == 2.5
    assert len([k for k in nxt if k.startswith("calibrate/")]) == 2 * 2 * 2 * 2  # rows x tasks x seeds x taus
    _finish(lab, rates={2.5: 0.25, 3.5: 0.75})
    evals = _advance(lab)
    assert len(evals) == 2 * 2 * 2 and all(k.startswith(("eval/fardp/", "eval/fardp_eq3/")) for k in evals)
    assert _job(lab, "eval/fardp_eq3/dual_switch_toggle/1/final/30000+10").config["runtime"]["tau"] == 3.5  # the best
    _finish(lab)
    assert _advance(lab) == []
    with lab.app.state.session_factory() as s:
        camp = service.get(s, "tiny")
        assert camp.status == "finished"
        st = report.status(s, camp)
        assert {c["state"] for c in st["cells"]} == {"waiting"} or st["counts"]  # no trials were run here
        n_jobs = s.query(Job).count()
        # extend: one more training seed, 5 more trials on the final block
        more = SPEC.replace("train_seeds: [0, 1]", "train_seeds: [0, 1, 2]")
        camp, created = service.submit(s, more, None, lab.dispatcher, lab.settings)
        s.commit()
    assert sorted(n.key for n in created) == sorted(f"train/{r}/{t}/2" for r in ("fardp", "fardp_eq3")
                                                    for t in ("dual_button_press", "dual_switch_toggle"))
    with lab.app.state.session_factory() as s:
        assert s.query(Job).count() == n_jobs + 4  # only the new trainings: nothing finished is redone
        more = more.replace("trials: 10}", "trials: 15}")
        camp, created = service.submit(s, more, None, lab.dispatcher, lab.settings)
        s.commit()
    extra = sorted(n.key for n in created)
    assert extra == sorted(f"eval/{r}/{t}/{s}/final/30010+5" for r in ("fardp", "hf_alone", "fardp_eq3")
                           for t in ("dual_button_press", "dual_switch_toggle") for s in (0, 1))


@pytest.mark.parametrize("change, key", [
    (lambda t: t.replace("overrides: [demos.episodes=4]", "overrides: [demos.episodes=5]"), "overrides"),
    (lambda t: t.replace("loss_weighting=eps", "loss_weighting=min_snr"), "rows.fardp_eq3.overrides"),
    (lambda t: t.replace("train_seeds: [0, 1]", "train_seeds: [1]"), "rows.fardp.train_seeds"),
    (lambda t: t.replace("trials: 10}", "trials: 5}"), "blocks.final"),
])
def test_a_submission_that_changes_the_protocol_is_refused(lab, change, key):
    with lab.app.state.session_factory() as s:
        service.submit(s, SPEC, None, lab.dispatcher, lab.settings)
        s.commit()
        with pytest.raises(AppError) as e:
            service.submit(s, change(SPEC), None, lab.dispatcher, lab.settings)
    assert e.value.status == 409 and key in e.value.message and "frozen" in e.value.message


def test_pause_creates_nothing_and_resume_requeues(lab):
    with lab.app.state.session_factory() as s:
        camp, _ = service.submit(s, SPEC, None, lab.dispatcher, lab.settings)
        s.commit()
        assert service.pause(s, camp) == 2  # both demos jobs were queued
        s.commit()
    _finish(lab)  # finishes nothing: both jobs were cancelled
    with lab.app.state.session_factory() as s:
        camp = service.get(s, "tiny")
        assert service.advance(s, camp, lab.dispatcher, lab.settings) == []
        n, created = service.resume(s, camp, lab.dispatcher, lab.settings)
        s.commit()
        assert (n, created, camp.status) == (2, [], "running")
    _finish(lab)
    assert len(_advance(lab)) == 8  # the trainings follow the resumed demos


@pytest.mark.parametrize("name", ["³", "9" * 5000, "12345678901234567890"])
def test_a_campaign_named_by_something_that_is_not_an_id_is_looked_up_by_name(lab, name):
    """'³'.isdigit() is true but int('³') fails, and 5,000 digits overflow int() and the id column: such a key is a
    name, which finds no campaign (404), never a server error (the fuzz test found the first)."""
    r = lab.get(f"/campaigns/{name}")
    assert r.status_code == 404, r.text


def _record_demos(lab, shas: dict[str, str]):
    """Finish the demos jobs as the worker does: the demos stage's result carries the recorded dataset's sha256."""
    with lab.app.state.session_factory() as s:
        for node in s.scalars(select(CampaignNode).where(CampaignNode.kind == "demos")):
            job = s.get(Job, node.job_id)
            job.status, job.workdir = "succeeded", f"/tmp/job{job.id}"
            for st in job.stages:
                st.status = "succeeded"
                st.result = {"episodes": 4, "provenance": {"commit": "abc", "demos_sha256": shas[node.task]}}
        s.commit()


def test_demos_that_are_not_the_specs_train_nothing_and_the_cells_say_why(lab):
    """Every row of a table trains on the same demos: a recording whose sha256 is not the spec's
    ``demos.<task>.sha256`` builds nothing, and each of that task's cells names the two hashes; a task whose demos
    match goes on."""
    good, bad, other = "a" * 64, "b" * 64, "c" * 64
    spec = SPEC.replace("rows:", f"demos:\n  dual_button_press: {{seed: 0, sha256: {good}}}\n"
                                 f"  dual_switch_toggle: {{seed: 0, sha256: {other}}}\nrows:")
    with lab.app.state.session_factory() as s:
        service.submit(s, spec, None, lab.dispatcher, lab.settings)
        s.commit()
    _record_demos(lab, {"dual_button_press": good, "dual_switch_toggle": bad})
    created = _advance(lab)
    assert created and all(k.split("/")[2] == "dual_button_press" for k in created), created
    with lab.app.state.session_factory() as s:
        cells = report.status(s, service.get(s, "tiny"))["cells"]
    switch = [c for c in cells if c["task"] == "dual_switch_toggle"]
    assert switch and all(c["state"] == "failed" and bad in c["detail"] and other in c["detail"]
                          and "demos.dual_switch_toggle.sha256" in c["detail"] for c in switch), switch[0]
    assert all(c["state"] != "failed" for c in cells if c["task"] == "dual_button_press")


def test_float16_rows_and_the_rows_on_their_run_act_with_the_exported_weights_in_calibration_and_eval(lab):
    """The spec's ``float16_rows``: FA-RDP's calibration and cells, and HF alone on FA-RDP's run, evaluate the float16
    export (eval.weights=float16), as the committed re-test's cells did; the variant, not listed, its own float32."""
    with lab.app.state.session_factory() as s:
        service.submit(s, SPEC + "float16_rows: [fardp]\n", None, lab.dispatcher, lab.settings)
        s.commit()
    for _ in range(3):  # demos, trainings, calibration
        _finish(lab, rates={2.5: 0.25, 3.5: 0.75})
        _advance(lab)
    weights = lambda key: _job(lab, key).config["eval"]["weights"]  # noqa: E731
    t = "dual_button_press"
    assert weights(f"calibrate/fardp/{t}/0/2.5") == "float16"
    assert weights(f"eval/fardp/{t}/1/final/30000+10") == "float16"
    assert weights(f"eval/hf_alone/{t}/0/final/30000+10") == "float16"
    assert weights(f"calibrate/fardp_eq3/{t}/0/2.5") == "float32"
    assert weights(f"eval/fardp_eq3/{t}/0/final/30000+10") == "float32"


def _import_trials(lab, camp_exp: int, row: str, method: str, task: str, train_seed: int, seeds) -> None:
    """Trials as an import brings them: in the campaign's experiment, no job, the row and training seed recorded."""
    body = [trial(task=task, method=method, seed=s, channels=0, experiment_id=camp_exp,
                  info={"row": row}, config={"stage1": {"optim": {"seed": train_seed}}}) for s in seeds]
    assert lab.post("/trials/bulk", {"trials": body}).status_code == 201


def test_imported_cells_are_not_run_again_and_a_training_whose_cells_are_all_imported_is_not_made(lab):
    """A campaign carried from another lab (its cells committed, then imported): submitting the spec makes only
    what is missing. The switch is imported whole (no demos, no training); on the button FA-RDP's seed-0 run has
    both its rows (FA-RDP and HF alone) imported, and FA-RDP Eq. 3's seed 1 half of its block."""
    with lab.app.state.session_factory() as s:
        camp = service.parse(SPEC)
        from backend.experiments.models import Experiment

        exp = Experiment(name="tiny")
        s.add(exp)
        s.commit()
        exp_id = exp.id
    final = range(30000, 30010)
    for seed in (0, 1):
        for row, method in (("fardp", "fardp"), ("hf_alone", "hf_alone"), ("fardp_eq3", "fardp")):
            _import_trials(lab, exp_id, row, method, "dual_switch_toggle", seed, final)
    for row, method in (("fardp", "fardp"), ("hf_alone", "hf_alone")):
        _import_trials(lab, exp_id, row, method, "dual_button_press", 0, final)
    _import_trials(lab, exp_id, "fardp_eq3", "fardp", "dual_button_press", 1, range(30000, 30005))
    _import_trials(lab, exp_id, "fardp", "fardp", "dual_button_press", 1, final)  # its run is for HF alone only
    with lab.app.state.session_factory() as s:
        camp, created = service.submit(s, SPEC, None, lab.dispatcher, lab.settings)
        s.commit()
        assert camp.experiment_id == exp_id
        missing = {(c.row, c.task, c.train_seed) for c in service.missing_cells(s, camp)}
    assert [n.key for n in created] == ["demos/dual_button_press"]  # the switch needs nothing
    assert missing == {("hf_alone", "dual_button_press", 1), ("fardp_eq3", "dual_button_press", 0),
                       ("fardp_eq3", "dual_button_press", 1)}
    _finish(lab)
    assert sorted(_advance(lab)) == ["train/fardp/dual_button_press/1", "train/fardp_eq3/dual_button_press/0",
                                     "train/fardp_eq3/dual_button_press/1"]
    _finish(lab)
    made = _advance(lab)  # the calibrations, and HF alone on FA-RDP's new run
    # τ is calibrated for the runs whose FA-RDP cells are to be made, not for the one FA-RDP's import holds
    assert sorted(k for k in made if k.startswith("calibrate/")) == [
        f"calibrate/fardp_eq3/dual_button_press/{s}/{t}" for s in (0, 1) for t in ("2.5", "3.5")]
    _finish(lab, rates={2.5: 0.25, 3.5: 0.75})
    evals = sorted(k for k in made + _advance(lab) if k.startswith("eval/"))
    assert evals == ["eval/fardp_eq3/dual_button_press/0/final/30000+10",
                     "eval/fardp_eq3/dual_button_press/1/final/30005+5",  # after the imported half
                     "eval/hf_alone/dual_button_press/1/final/30000+10"]
    _finish(lab)
    assert _advance(lab) == []
    with lab.app.state.session_factory() as s:
        assert service.get(s, "tiny").status == "finished"


def test_a_scoped_submission_runs_only_that_part_and_a_later_one_runs_the_rest(lab):
    """A frozen spec run a piece at a time on the machines there are: the scope (rows, tasks, training seeds) says
    what runs now; the campaign's cells stay the spec's, the others say they wait outside the scope."""
    r = lab.post("/campaigns", {"spec": SPEC, "scope": {"rows": ["hf_alone"], "train_seeds": [7]}})
    assert r.status_code == 422 and "scope.train_seeds: 7 is not one of the spec's (0, 1)" in r.json()["detail"]
    r = lab.post("/campaigns", {"spec": SPEC, "scope": {"rows": ["hf_alone"], "tasks": ["dual_button_press"],
                                                        "train_seeds": [1]}})
    assert r.status_code == 201 and r.json()["created"] == ["demos/dual_button_press"]
    _finish(lab)
    assert _advance(lab) == ["train/fardp/dual_button_press/1"]  # HF alone's cells need FA-RDP's run
    _finish(lab)
    assert _advance(lab) == ["eval/hf_alone/dual_button_press/1/final/30000+10"]  # not FA-RDP's τ or cells
    _finish(lab)
    assert _advance(lab) == []
    with lab.app.state.session_factory() as s:
        st = report.status(s, service.get(s, "tiny"))
        assert st["scope"] == {"rows": ["hf_alone"], "tasks": ["dual_button_press"], "train_seeds": [1]}
        waiting = [c for c in st["cells"] if c["state"] == "waiting"]
        assert len(waiting) == len(st["cells"]) - 1
        assert {c["detail"] for c in waiting} == {"not in the scope of the last submission"}
        assert service.get(s, "tiny").status == "running"  # not finished: the rest of the spec is not run yet
        camp, created = service.submit(s, SPEC, None, lab.dispatcher, lab.settings)  # no scope: all of it
        s.commit()
    assert sorted(n.key for n in created) == [  # the rest, and FA-RDP's τ on the run HF alone's scope trained
        "calibrate/fardp/dual_button_press/1/2.5", "calibrate/fardp/dual_button_press/1/3.5",
        "demos/dual_switch_toggle", "train/fardp/dual_button_press/0", "train/fardp_eq3/dual_button_press/0",
        "train/fardp_eq3/dual_button_press/1"]


def test_a_running_training_says_how_far_its_stage_is_and_how_long_it_has_left(lab, monkeypatch):
    """A campaign runs for hours: the cell waiting on a training names the stage's share done and the time it has
    left at its pace so far, and says nothing of a pace before the stage has measured any."""
    from datetime import timedelta

    from backend.db import utcnow
    now = utcnow()
    monkeypatch.setattr(report, "utcnow", lambda: now)  # the estimate at a fixed moment, however slow the test
    with lab.app.state.session_factory() as s:
        service.submit(s, SPEC, None, lab.dispatcher, lab.settings)
        s.commit()
    _finish(lab)
    _advance(lab)

    def detail():
        with lab.app.state.session_factory() as s:
            cells = report.status(s, service.get(s, "tiny"))["cells"]
        return next(c["detail"] for c in cells
                    if (c["row"], c["task"], c["train_seed"]) == ("fardp", "dual_button_press", 0))

    key = "train/fardp/dual_button_press/0"
    with lab.app.state.session_factory() as s:
        job = s.get(Job, s.scalar(select(CampaignNode.job_id).where(CampaignNode.key == key)))
        job.status, job.current_stage, job.metrics = "running", "stage1", {"step": 2500}
        stage = next(st for st in job.stages if st.name == "stage1")
        stage.status, stage.started_at, stage.progress = "running", now - timedelta(minutes=10), 0.0
        s.commit()
        job_id = job.id
    assert detail() == f"training: running stage1 step 2500 (job {job_id})"  # no progress yet: no estimate
    with lab.app.state.session_factory() as s:
        next(st for st in s.get(Job, job_id).stages if st.name == "stage1").progress = 0.25
        s.commit()
    with lab.app.state.session_factory() as s:
        names = [st.name for st in s.get(Job, job_id).stages]
    after = names[names.index("stage1") + 1:]  # the stages still to come, whose pace nothing has measured
    assert after == ["stage2", "stage3"]
    assert detail() == (f"training: running stage1 step 2500, 25% of stage1, about 30 min left in it, then "
                        f"{', '.join(after)} (job {job_id})")
