"""The lab's verdicts (backend.results.verdicts, what a campaign's verdicts call) judge trials of several
networks stratified by task x training seed, and call a claim equivalent only at a margin passed to them (a
campaign spec's declared ``equivalence_margin``)."""
from __future__ import annotations

import pytest

from lab_helpers import Lab, trial

from backend.results import verdicts


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def test_lab_verdicts_stratify_by_training_seed_and_use_the_declared_margin(lab):
    body = []
    for method, wins in (("fardp", 100), ("implicit_rdp", 102)):  # 50.0% vs 51.0% on 200 trials per network
        for ts in (0, 1):
            body += [trial(method=method, seed=30000 + i, channels=0, info={"train_seed": ts},
                           outcome="success" if (i + 3 * (method == "fardp")) % 200 < wins else "failure")
                     for i in range(200)]
    for i in range(0, len(body), 100):
        r = lab.post("/trials/bulk", {"trials": body[i:i + 100]})
        assert r.status_code == 201, r.text
    with lab.app.state.session_factory() as session:
        plain = verdicts.report(session, source="sim")
        declared = verdicts.report(session, source="sim", margin=0.10)
    claim = "Table I: FA-RDP > ImplicitRDP"
    (v,) = [v for v in plain["verdicts"] if v["claim"] == claim]
    (w,) = [v for v in declared["verdicts"] if v["claim"] == claim]
    assert v["verdict"] == "undecided" and "2 task x training seed strata" in v["effect"]
    assert "over training seeds" in v["effect"] and v["margin"] is None
    assert w["verdict"] == "equivalent" and w["margin"] == 0.10 and "TOST at +-10 points" in w["detail"]
    assert "equivalence by TOST at the declared +-10 points" in declared["text"]
    assert {"row": "fardp", "task": "dual_button_press", "train_seeds": [0, 1]} in plain["replicates"]
