"""benchmarks/paper_tables.py keeps one results file across runs: finished rows are not redone, rows of another
protocol are refused, and the tables print from what the file holds."""
from __future__ import annotations

import json

import pytest

from benchmarks import paper_tables

ROW = {"k": 3, "n": 4, "latency_median_ms": 5.0}


def _file(tmp_path, **head):
    path = tmp_path / "results.json"
    data = {"preset": "tiny", "trials": 4, "overrides": [], "results": {"regression": {"dual_button_press": ROW}}}
    path.write_text(json.dumps({**data, **head}))
    return path


def _run(tmp_path, path, *extra):
    return paper_tables.main(["--preset", "tiny", "--trials", "4", "--tasks", "dual_button_press", "--methods",
                              "regression", "--out", str(tmp_path / "out"), "--results", str(path), *extra])


def test_a_row_already_in_the_results_file_is_not_trained_again(tmp_path, capsys):
    path = _file(tmp_path)
    assert _run(tmp_path, path) == 0
    out = capsys.readouterr().out
    assert "already" in out and "3/4" in out and "Regression Policy w/ Force" in out
    assert not (tmp_path / "out" / "dual_button_press").exists()  # no demos recorded, nothing trained
    assert json.loads(path.read_text())["results"]["regression"]["dual_button_press"] == ROW


def test_rows_of_another_protocol_are_refused(tmp_path):
    with pytest.raises(SystemExit, match="not .*'trials': 4"):
        _run(tmp_path, _file(tmp_path, trials=20))


def test_thread_and_demo_worker_counts_are_not_part_of_the_protocol(tmp_path, capsys):
    assert _run(tmp_path, _file(tmp_path), "stage1.threads=1", "stage3.optim.threads=1", "demos.workers=1") == 0
    with pytest.raises(SystemExit, match="overrides"):
        _run(tmp_path, _file(tmp_path), "stage1.steps=10")


def test_print_only_prints_the_merged_tables(tmp_path, capsys):
    assert _run(tmp_path, _file(tmp_path), "--print-only") == 0
    assert "Table I" in capsys.readouterr().out


def test_print_only_reads_a_file_of_any_protocol_and_names_it(tmp_path, capsys):
    path = _file(tmp_path, trials=20, overrides=["demos.lanes_per_layout=4"])
    assert paper_tables.main(["--results", str(path), "--tasks", "dual_button_press", "--print-only"]) == 0
    out = capsys.readouterr().out
    assert "20 trials" in out and "demos.lanes_per_layout=4" in out and "3/4" in out
    with pytest.raises(SystemExit, match="no such results file"):
        paper_tables.main(["--results", str(tmp_path / "missing.json"), "--print-only"])


def test_put_writes_each_row_at_once(tmp_path):
    store = paper_tables.ResultsFile.open(tmp_path / "r" / "results.json", "tiny", 4, [])
    store.put("dp", "dual_switch_toggle", ROW)
    again = paper_tables.ResultsFile.open(tmp_path / "r" / "results.json", "tiny", 4, [])
    assert again.has("dp", "dual_switch_toggle") and not again.has("dp", "dual_button_press")


def test_two_runs_sharing_a_results_file_keep_each_others_rows(tmp_path):
    """One run per core, one file: a row written by the other run since this one opened the file is kept."""
    path = tmp_path / "r" / "results.json"
    a = paper_tables.ResultsFile.open(path, "tiny", 4, [])
    b = paper_tables.ResultsFile.open(path, "tiny", 4, [])
    a.put("dp", "dual_switch_toggle", ROW)
    b.put("rdp", "dual_switch_toggle", ROW)
    again = paper_tables.ResultsFile.read(path)
    assert again.has("dp", "dual_switch_toggle") and again.has("rdp", "dual_switch_toggle")


def test_the_demos_follow_the_runs_demos_settings(tmp_path):
    """A results file recorded under demos.lanes_per_layout=4 must hold rows trained on four lanes per layout:
    the benchmark's demos take the run's demos.* settings, as the pipeline's demos stage does."""
    from fardp.data.episodes import EpisodeDataset
    from fardp.experiment import load_experiment

    cfg = load_experiment("tiny", ["demos.lanes_per_layout=2"])
    path = paper_tables.task_demos("dual_button_press", tmp_path, cfg, episodes=2)
    ds = EpisodeDataset(path)
    a, b = (ds.load(n) for n in ds.names)
    assert a.attrs["seed"] == b.attrs["seed"] and a.attrs["lane"] != b.attrs["lane"]
    assert not (tmp_path / "demos.zarr.partial").exists()
    assert paper_tables.task_demos("dual_button_press", tmp_path, cfg, episodes=2) == path  # reused, not redone


def test_two_tables_started_at_once_on_one_out_record_the_demos_once(tmp_path, monkeypatch):
    """One table per core on a shared --out: the second waits for the first's recording and reuses it, instead
    of recording into the same partial folder and deleting the other's arrays half-way (seen in session 22)."""
    import threading

    from benchmarks import sim_demos
    from fardp.data.episodes import EpisodeDataset
    from fardp.experiment import load_experiment

    cfg = load_experiment("tiny", [])
    calls, real = [], sim_demos.record_demos

    def recording(*args, **kw):
        calls.append(threading.get_ident())
        return real(*args, **kw)

    monkeypatch.setattr(sim_demos, "record_demos", recording)
    paths, errors = [], []

    def table():
        try:
            paths.append(paper_tables.task_demos("dual_button_press", tmp_path, cfg, episodes=2))
        except Exception as e:  # noqa: BLE001 - the race shows up as any error of the loser
            errors.append(e)

    threads = [threading.Thread(target=table) for _ in range(2)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    assert errors == [] and len(calls) == 1 and paths[0] == paths[1]
    assert len(EpisodeDataset(paths[0]).names) == 2


def test_consistency_alone_needs_only_fardps_stage1():
    """A task whose FA-RDP rows are done but whose Consistency row is not retrains FA-RDP's Stage 1 only (the
    network Consistency distils); FA-RDP or either hf_* row needs all three stages; other methods need none."""
    assert paper_tables.stages_needed("fardp", ["consistency"]) == ["stage1"]
    assert paper_tables.stages_needed("fardp", ["meanflow", "consistency"]) == ["stage1"]
    assert paper_tables.stages_needed("fardp", ["hf_alone", "consistency"]) == ["stage1", "stage2", "stage3"]
    assert paper_tables.stages_needed("fardp", ["fardp"]) == ["stage1", "stage2", "stage3"]
    assert paper_tables.stages_needed("fardp", ["regression", "implicit_rdp"]) == []
    # the runs other rows build on come from the registry, not from names in the benchmark
    assert paper_tables.base_runs(["consistency", "dp"]) == ["fardp"] and paper_tables.base_runs(["dp"]) == []


def test_an_average_over_fewer_tasks_than_the_table_is_marked():
    full = {t: {"k": 1, "n": 4} for t in ("dual_box_flip", "dual_button_press")}
    text = paper_tables.format_tables({"dp": full, "rdp": {"dual_button_press": {"k": 4, "n": 4}}},
                                      ["dual_box_flip", "dual_button_press"])
    dp_row = next(line for line in text.splitlines() if line.startswith("DP "))
    rdp_row = next(line for line in text.splitlines() if line.startswith("RDP "))
    assert "25.0%" in dp_row and "25.0%*" not in dp_row  # both tasks: a plain pooled average
    assert "100.0%*" in rdp_row  # the box is missing: the average of one task is marked


def test_a_variant_row_trains_its_method_under_its_own_settings_in_its_own_run(tmp_path, monkeypatch):
    """fardp_eq3 is FA-RDP with the paper's Eq. 3 loss: the registered method, its own run folder and Stage 1
    (never FA-RDP's Min-SNR one), and the variant's override after the table's, so that it wins."""
    import fardp.pipeline

    seen = {}
    monkeypatch.setattr(fardp.pipeline, "run_pipeline", lambda spec, run, hooks: seen.update(spec=spec, run=run))
    demos = tmp_path / "demos.zarr"
    demos.mkdir()
    run = paper_tables.train_method("fardp_eq3", "dual_switch_toggle", tmp_path, demos, "tiny",
                                    ["model.diffusion.loss_weighting=min_snr"])
    assert run == tmp_path / "fardp_eq3" and seen["run"] == run
    assert seen["spec"].method == "fardp"
    assert seen["spec"].overrides[-1] == "model.diffusion.loss_weighting=eps"
    assert not (run / "stage1").exists()  # its own Stage 1, not a link to FA-RDP's
    assert paper_tables.base_method("fardp_eq3") == "fardp" and paper_tables.base_method("dp") == "dp"
