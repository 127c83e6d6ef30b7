"""Issue 41/42: campaign specs are typed YAML, validated with errors that name the key; the committed
campaigns/retest_v4.yaml is protocol v2 exactly as the re-test made its cells (every cell resolves to the config
its committed JSONL header holds, and to the override list that header records), and campaigns/replicates_v1.yaml
freezes the same protocol for three training seeds on the final and confirmation blocks."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml

from fardp.campaign.spec import load_spec, parse_spec
from fardp.config import ConfigError, to_dict
from backend.config_key import config_key
from fardp.eval import tables
from fardp.eval.trial_rows import read_cell
from fardp.experiment import config_from_stored
from fardp.vocabulary.config_keys import SPEED_ONLY_KEYS, matches

REPO = Path(__file__).resolve().parent.parent
RETEST = REPO / "campaigns" / "retest_v4.yaml"
REPLICATES = REPO / "campaigns" / "replicates_v1.yaml"
RESULTS = REPO / "benchmarks" / "results" / "retest_v4.json"


def test_the_retest_spec_resolves_to_the_configs_of_its_committed_cells():
    spec = load_spec(RETEST)
    data = json.loads(RESULTS.read_text())
    assert (spec.preset, spec.protocol, spec.latency) == (data["preset"], data["protocol"], data["latency"])
    assert spec.overrides == data["overrides"] and spec.task_overrides == data["task_overrides"]
    assert {t: d.sha256 for t, d in spec.demos.items()} == data["demos"]
    assert list(spec.blocks) == [data["block"]] and spec.blocks["final"].trials == data["trials"]
    assert set(spec.rows) == set(data["results"]) == set(tables.all_rows())
    assert list(spec.rows) == tables.all_rows() and spec.tasks == tables.TASKS
    for row, per_task in data["results"].items():
        assert spec.label(row) == tables.LABELS[row]
        for task, cell in per_task.items():
            # protocol v2's list: the file's, then the task's, then the variant's (each later one wins)
            v2 = data["overrides"] + data["task_overrides"].get(task, []) + tables.variant_overrides(row)
            assert spec.overrides_of(row, task) == v2, (row, task)
            header, rows = read_cell(RESULTS.parent / cell["trials_file"])
            # the same list, thread and worker counts aside (a row made under the v3 list has the box's option
            # in its base list: the same config)
            measured = [o for o in header["overrides"] if not matches(o.split("=", 1)[0].strip(), SPEED_ONLY_KEYS)]
            assert sorted(measured) == sorted(v2), (row, task)
            assert header["registered_method"] == spec.rows[row].method
            stored = to_dict(config_from_stored(header["config"]))
            assert config_key(stored) == config_key(to_dict(spec.config(row, task, 0))), (row, task)
            assert [r["seed"] for r in rows] == spec.block_seeds("final")
    # shared trainings as the re-test ran them: HF alone, HF-distilled alone and Consistency use FA-RDP's
    assert {r for r in spec.rows if spec.rows[r].shares} == {"hf_alone", "hf_distilled", "consistency"}
    assert {r for r in spec.rows if spec.owner(r) == "fardp"} == {"fardp", "hf_alone", "hf_distilled", "consistency"}
    assert len(spec.trainings()) == 8 * 3 and len(spec.cells()) == 11 * 3


def test_the_replicates_spec_freezes_the_same_protocol_for_three_networks_and_two_blocks():
    retest, spec = load_spec(RETEST), load_spec(REPLICATES)
    for key in ("protocol", "preset", "tasks", "overrides", "task_overrides", "demos", "latency", "calibration",
                "latency_profile"):
        assert getattr(spec, key) == getattr(retest, key), key
    assert list(spec.rows) == ["rdp", "implicit_rdp", "fardp", "hf_distilled", "hf_alone"]
    assert {r: spec.seeds_of(r) for r in spec.rows} == {r: [0, 1, 2] for r in spec.rows}
    assert spec.block_seeds("final") == list(range(30000, 30100))
    assert spec.block_seeds("confirmation") == list(range(40000, 40100))
    assert spec.equivalence_margin == 0.10 and "equivalence_margin" in yaml.safe_load(REPLICATES.read_text())
    for row in spec.rows:
        for task in spec.tasks:
            assert spec.overrides_of(row, task) == retest.overrides_of(row, task)
    assert len(spec.trainings()) == 3 * 3 * 3  # FA-RDP, ImplicitRDP, RDP; HF rows evaluate FA-RDP's runs
    assert len(spec.cells()) == 5 * 3 * 3 * 2


def _broken(change) -> str:
    data = yaml.safe_load(RETEST.read_text())
    change(data)
    with pytest.raises(ConfigError) as e:
        parse_spec(copy.deepcopy(data))
    return str(e.value)


@pytest.mark.parametrize("change, key", [
    (lambda d: d.update(colour="red"), "unknown config key colour"),
    (lambda d: d["rows"]["dp"].update(method="dpp"), "rows.dp.method"),
    (lambda d: d["rows"]["hf_alone"].pop("shares"), "rows.hf_alone.shares"),
    (lambda d: d["rows"]["hf_alone"].update(shares="rdp"), "rows.hf_alone.shares"),
    (lambda d: d["rows"]["rdp"].update(shares="fardp"), "rows.rdp.shares"),
    (lambda d: d["rows"]["hf_alone"].update(train_seeds=[1]), "rows.hf_alone.train_seeds"),
    (lambda d: d["rows"]["fardp_eq3"].update(overrides=["model.diffusion.colour=1"]), "rows.fardp_eq3 on"),
    (lambda d: d["rows"]["fardp_eq3"].update(overrides=["stage1.optim.seed=3"]), "rows.fardp_eq3.overrides[0]"),
    (lambda d: d["blocks"]["final"].update(start=29999), "blocks.final"),
    (lambda d: d["blocks"].update(development={"start": 10000, "trials": 5}), "blocks.development"),
    (lambda d: d["calibration"].update(start=30000), "calibration"),
    (lambda d: d.update(tasks=["dual_box_flip", "peg_in_hole"]), "tasks[1]"),
    (lambda d: d["demos"]["dual_box_flip"].update(dataset="/data/demos.zarr", sha256=""), "demos.dual_box_flip.sha256"),
    (lambda d: d["task_overrides"].update(dual_peg=["data.end_at_retract=true"]), "task_overrides.dual_peg"),
    (lambda d: d["task_overrides"]["dual_box_flip"].append("data.end_at_success"), "task_overrides.dual_box_flip[1]"),
    (lambda d: d.update(latency="0.02"), "latency"),
    (lambda d: d.update(equivalence_margin=10), "equivalence_margin"),
    (lambda d: d.update(train_seeds=[0, 0]), "train_seeds"),
    (lambda d: d["blocks"]["final"].update(trials="many"), "blocks.final.trials"),
])
def test_a_broken_spec_is_refused_naming_the_key(change, key):
    assert key in _broken(change)
