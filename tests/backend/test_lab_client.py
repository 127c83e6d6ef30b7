"""``fardp.tracking.Client`` against a live server: a TrialRecord with traces round-trips, and a
retried upload never duplicates."""
from __future__ import annotations

import numpy as np
import pytest

from fardp.records import Trace, TrialRecord
from fardp.tracking import Client, ClientError
from lab_helpers import Lab
from lab_server import LiveServer


def _record(i: int, source="real") -> TrialRecord:
    t = np.arange(300) / 30.0
    return TrialRecord(task="dual_switch_toggle", method="fardp", outcome="failure" if i % 2 else "success",
                       failure_category="lost_contact" if i % 2 else None, lane="right", source=source, seed=i,
                       info={"robot": "rizon4", "latency_ms": np.float32(12.5)},
                       traces={"force_z": Trace(t, np.sin(t) * 10), "sigma": Trace(t[::3], np.cos(t[::3]))})


def test_client_upload_read_annotate(sqlite_url, tmp_path):
    lab = Lab(sqlite_url, tmp_path)
    with LiveServer(lab.app) as srv:
        c = Client(srv.url, lab.tokens["annotator"])
        rec = _record(1)
        first = c.upload_trial(rec)
        assert first["created"] is True
        again = c.upload_trial(rec)  # e.g. a retry after a lost response
        assert again["created"] is False and again["trial"]["id"] == first["trial"]["id"]
        tid = first["trial"]["id"]
        t, v = c.trace(tid, "force_z", raw=True)
        np.testing.assert_array_equal(v, rec.traces["force_z"].values)
        np.testing.assert_array_equal(t, rec.traces["force_z"].t)
        _, v_small = c.trace(tid, "force_z", points=50)
        assert len(v_small) <= 50 and v_small.max() == rec.traces["force_z"].values.max()
        folder = tmp_path / "trials"
        for i in range(2, 6):
            _record(i).save(folder)
        ids = c.upload_folder(folder)
        assert len(ids) == 4 and c.upload_folder(folder) == ids  # idempotent
        assert c.trials(source="real")["total"] == 5
        c.annotate(tid, "success", lane="left", note="the sensor glitched; it did succeed")
        assert c.trial(tid)["eff_outcome"] == "success"
        res = c.results(source="real")
        assert res["rates"][0]["n"] == 5
        with pytest.raises(ClientError) as e:
            Client(srv.url, lab.tokens["viewer"]).upload_trial(_record(9))
        assert e.value.status == 403
