"""benchmarks/training_handover.py: a training stopped in one session, handed over, and resumed in the next by
``paper_tables.py --resume-from`` ends with the very network an uninterrupted run makes; a run on other demos
or under another config is refused the hand-over (a config key added since the hand-over was written counts
at its default). Tiny runs of a real baseline on a real sim task."""
import json

import pytest
import torch

from benchmarks import paper_tables, training_handover as handover
from fardp.config import to_dict
from fardp.experiment import load_experiment
from fardp.pipeline import JobSpec, StageHooks, Stopping, run_pipeline, stage_done
from fardp.rundir import load, save_atomic, sha256

TASK, ROW = "dual_button_press", "regression"
TINY = ["stage1.optim.threads=1", "stage1.optim.steps=24", "stage1.optim.batch_size=8", "stage1.optim.lr=2e-3",
        "stage1.optim.ckpt_every=100"]


def _tables(tmp_path, out, *extra):
    return paper_tables.main(["--protocol", "v2", "--preset", "tiny", "--trials", "2", "--demos", "4",
                              "--tasks", TASK, "--methods", ROW, "--out", str(tmp_path / out),
                              "--results", str(tmp_path / f"{out}.json"), "--weights", "none", *extra, "--", *TINY])


def _final_weights(run):
    ck = load(run / "stage1" / f"{ROW}.pt")
    return ck["state"]["ema"]["model"], ck["state"]["model"], ck["state"]["step"]


def _stopped_run(tmp_path, at: int):
    """A session's run of the row, stopped at step ``at`` as a session's end stops it (the checkpoint keeps
    that step, with the optimiser, EMA and RNG state)."""
    root = tmp_path / "session1" / TASK
    cfg = load_experiment("tiny", TINY)
    demos = paper_tables.task_demos(TASK, root, cfg, 4)
    run = root / ROW
    paper_tables.link(demos, run / "demos" / "demos.zarr")
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return calls["n"] > at  # checked before each step: steps 1..at run, then the stop

    with pytest.raises(Stopping):
        run_pipeline(JobSpec(task=TASK, method=ROW, preset="tiny", overrides=TINY, stages=["stage1"]), run,
                     StageHooks(should_cancel=stop, should_stop=lambda: True))
    assert stage_done(run, "stage1") is None
    return tmp_path / "session1", run


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("handover")
    assert _tables(tmp, "straight") == 0  # one uninterrupted run, for reference
    out1, run1 = _stopped_run(tmp, at=10)
    dest = tmp / "handover"
    written = handover.save(out1, dest, commit="abc1234")
    seen = {"written": written, "files": sorted(p.name for p in (dest / TASK / ROW).rglob("*"))}
    assert _tables(tmp, "resumed", "--resume-from", str(dest)) == 0  # a new session: new run folders
    return tmp, dest, seen


@pytest.mark.slow
def test_a_stopped_training_resumes_in_the_next_session_and_ends_as_an_uninterrupted_run(sessions):
    tmp, dest, seen = sessions
    assert [(m["row"], m["stage"], m["step"], m["commit"]) for m in seen["written"]] == [(ROW, "stage1", 10, "abc1234")]
    assert seen["files"] == sorted([f"{ROW}.pt", handover.META, "stage1"])
    straight = _final_weights(tmp / "straight" / TASK / ROW)
    resumed = _final_weights(tmp / "resumed" / TASK / ROW)
    assert resumed[2] == straight[2] == 24
    for a, b in zip(straight[:2], resumed[:2]):  # EMA and raw weights, tensor for tensor
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    row = json.loads((tmp / "resumed.json").read_text())["results"][ROW][TASK]
    assert row["resumed"] == {"stage": "stage1", "step": 10, "commit": "abc1234"}
    assert not (dest / TASK).exists()  # finished: the hand-over is removed


@pytest.mark.slow
def test_a_hand_over_is_refused_by_a_run_on_other_demos_or_another_config(tmp_path):
    out1, run1 = _stopped_run(tmp_path, at=6)
    dest = tmp_path / "handover"
    (meta,) = handover.save(out1, dest)
    cfg = to_dict(load_experiment("tiny", TINY))
    with pytest.raises(handover.HandoverConflict, match="one demo set"):
        handover.restore(tmp_path / "a", dest, TASK, ROW, "0" * 64, cfg)
    other = to_dict(load_experiment("tiny", TINY + ["stage1.optim.lr=1e-3"]))
    with pytest.raises(handover.HandoverConflict, match="stage1.optim.lr"):
        handover.restore(tmp_path / "b", dest, TASK, ROW, meta["demos_hash"], other)
    # thread counts only change how fast: a run with other threads takes it
    threads = to_dict(load_experiment("tiny", TINY + ["stage1.optim.threads=2"]))
    assert handover.restore(tmp_path / "c", dest, TASK, ROW, meta["demos_hash"], threads)["step"] == 6
    assert (tmp_path / "c" / "stage1" / f"{ROW}.pt").exists()
    # a run that has its own checkpoint of the stage keeps it
    assert handover.restore(tmp_path / "c", dest, TASK, ROW, meta["demos_hash"], cfg) is None
    # a hand-over trained before a config key existed is the row that leaves the key at its default
    ck_path = dest / TASK / ROW / meta["file"]
    ck = load(ck_path)
    del ck["config"]["data"]["end_at_retract"]
    save_atomic(ck, ck_path)
    (dest / TASK / ROW / handover.META).write_text(json.dumps({**meta, "sha256": sha256(ck_path)}))
    assert handover.restore(tmp_path / "e", dest, TASK, ROW, meta["demos_hash"], cfg)["step"] == 6
    new_key = to_dict(load_experiment("tiny", TINY + ["data.end_at_retract=true"]))
    with pytest.raises(handover.HandoverConflict, match="data.end_at_retract"):
        handover.restore(tmp_path / "f", dest, TASK, ROW, meta["demos_hash"], new_key)
    # a key this code no longer reads is named, not ignored
    ck["config"]["data"]["retired_option"] = 1
    save_atomic(ck, ck_path)
    (dest / TASK / ROW / handover.META).write_text(json.dumps({**meta, "sha256": sha256(ck_path)}))
    with pytest.raises(handover.HandoverConflict, match="data.retired_option"):
        handover.restore(tmp_path / "g", dest, TASK, ROW, meta["demos_hash"], cfg)
    # a damaged file is refused
    (dest / TASK / ROW / meta["file"]).write_bytes(b"not a checkpoint")
    with pytest.raises(handover.HandoverConflict, match="not the file"):
        handover.restore(tmp_path / "d", dest, TASK, ROW, meta["demos_hash"], cfg)


FA = "fardp"
FA_TINY = ["stage1.optim.threads=1", "stage1.optim.steps=12", "stage1.optim.batch_size=8",
           "stage2.optim.steps=8", "stage2.optim.batch_size=8", "stage3.optim.steps=16", "stage3.optim.batch_size=8",
           "stage3.optim.ckpt_every=100"]
FA_STAGES = ["stage1", "stage2", "stage3"]


def _fa_run(root, demos, stop_in_stage3_at=None):
    """FA-RDP's three stages in ``root/fardp``; stopped at Stage 3's step ``stop_in_stage3_at`` when given."""
    run = root / FA
    paper_tables.link(demos, run / "demos" / "demos.zarr")
    spec = JobSpec(task=TASK, method=FA, preset="tiny", overrides=FA_TINY, stages=FA_STAGES)
    if stop_in_stage3_at is None:
        run_pipeline(spec, run)
        return run
    calls = {"n": 0}

    def stop():
        if stage_done(run, "stage2") is None:
            return False
        calls["n"] += 1
        return calls["n"] > stop_in_stage3_at

    with pytest.raises(Stopping):
        run_pipeline(spec, run, StageHooks(should_cancel=stop, should_stop=lambda: True))
    return run


@pytest.mark.slow
def test_a_run_stopped_in_a_later_stage_hands_over_its_finished_stages_and_resumes_exactly(tmp_path):
    """A run stopped in Stage 3 (a session's end in FA-RDP's last stage) takes its finished Stage 1 and 2 to
    the next session: they are not trained again there, and Stage 3 ends as an uninterrupted run's does.
    Before, only the stage in training travelled, and the next session began again at Stage 1."""
    cfg = load_experiment("tiny", FA_TINY)
    demos = paper_tables.task_demos(TASK, tmp_path / "session1" / TASK, cfg, 4)  # where paper_tables keeps them
    straight = _fa_run(tmp_path / "straight", demos)
    run1 = _fa_run(tmp_path / "session1" / TASK, demos, stop_in_stage3_at=5)
    assert stage_done(run1, "stage3") is None and load(run1 / "stage3" / "stage3.pt")["state"]["step"] == 5
    dest = tmp_path / "handover"
    (meta,) = handover.save(tmp_path / "session1", dest, commit="abc1234")
    assert (meta["stage"], meta["step"]) == ("stage3", 5)
    assert [d["stage"] for d in meta["finished"]] == ["stage1", "stage2"]
    assert {"DONE.json", "stage1.pt"} <= set(meta["finished"][0]["files"])
    full = to_dict(cfg)

    # a damaged finished stage is refused before anything is put in the run
    good = (dest / TASK / FA / "stage2" / "stage2.pt").read_bytes()
    (dest / TASK / FA / "stage2" / "stage2.pt").write_bytes(b"damaged")
    with pytest.raises(handover.HandoverConflict, match="finished stage2's stage2.pt"):
        handover.restore(tmp_path / "refused", dest, TASK, FA, meta["demos_hash"], full)
    assert not (tmp_path / "refused").exists()
    (dest / TASK / FA / "stage2" / "stage2.pt").write_bytes(good)

    run2 = tmp_path / "session2" / FA
    assert handover.restore(run2, dest, TASK, FA, meta["demos_hash"], full)["step"] == 5
    for stage in ("stage1", "stage2"):  # the finished stages, byte for byte, done
        assert stage_done(run2, stage) is not None
        assert sha256(run2 / stage / f"{stage}.pt") == sha256(run1 / stage / f"{stage}.pt")
    paper_tables.link(demos, run2 / "demos" / "demos.zarr")
    logs = []
    run_pipeline(JobSpec(task=TASK, method=FA, preset="tiny", overrides=FA_TINY, stages=FA_STAGES), run2,
                 StageHooks(on_log=logs.append))
    assert "stage1: already done, skipping" in logs and "stage2: already done, skipping" in logs
    a, b = load(straight / "stage3" / "stage3.pt")["state"], load(run2 / "stage3" / "stage3.pt")["state"]
    assert a["step"] == b["step"] == 16
    for wa, wb in ((a["model"], b["model"]), (a["ema"]["model"], b["ema"]["model"])):  # raw and EMA weights
        assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    assert handover.retire(run2, dest, TASK, FA) and not (dest / TASK).exists()


@pytest.mark.slow
def test_a_run_trained_through_but_not_evaluated_is_handed_over_when_its_row_is_missing(tmp_path):
    """A session that ends in a row's tau sweep or cell has nothing in training, but three finished stages:
    given the results file, ``save`` hands them over (``stage`` null) unless the row is in it, and the next
    session's pipeline skips every stage."""
    cfg = load_experiment("tiny", FA_TINY)
    out = tmp_path / "session1"
    demos = paper_tables.task_demos(TASK, out / TASK, cfg, 4)
    run1 = _fa_run(out / TASK, demos)
    dest = tmp_path / "handover"
    assert handover.save(out, dest) == []  # without the results file: as before, nothing in training
    results = tmp_path / "results.json"
    results.write_text(json.dumps({"results": {FA: {TASK: {"k": 1, "n": 2}}}}))
    assert handover.save(out, dest, evaluated=handover.evaluated_rows(results)) == []  # evaluated: not wanted
    results.write_text(json.dumps({"results": {"dp": {TASK: {"k": 1, "n": 2}}}}))
    (meta,) = handover.save(out, dest, evaluated=handover.evaluated_rows(results))
    assert meta["stage"] is None and [d["stage"] for d in meta["finished"]] == FA_STAGES
    assert handover.describe(meta).startswith("trained through")
    run2 = tmp_path / "session2" / FA
    assert handover.restore(run2, dest, TASK, FA, meta["demos_hash"], to_dict(cfg)) == meta
    assert handover.restore(run2, dest, TASK, FA, meta["demos_hash"], to_dict(cfg)) is None  # has it already
    paper_tables.link(demos, run2 / "demos" / "demos.zarr")
    logs = []
    run_pipeline(JobSpec(task=TASK, method=FA, preset="tiny", overrides=FA_TINY, stages=FA_STAGES), run2,
                 StageHooks(on_log=logs.append))
    assert all(f"{s}: already done, skipping" in logs for s in FA_STAGES), logs
    assert sha256(run2 / "stage3" / "stage3.pt") == sha256(run1 / "stage3" / "stage3.pt")
    assert handover.retire(run2, dest, TASK, FA) and not (dest / TASK).exists()
