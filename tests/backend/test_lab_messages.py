"""Validation answers name the field in words (issue 47): ``seed: must be ≥ 0``, not pydantic's
``body.seed: Input should be greater than or equal to 0``; the machine-readable ``field`` keeps the location."""
from __future__ import annotations

import pytest

from backend.errors import in_words
from lab_helpers import Lab


@pytest.fixture
def lab(db_url, tmp_path):
    return Lab(db_url, tmp_path)


def test_a_job_with_a_negative_seed_says_so_in_words(lab):
    r = lab.post("/jobs", {"task": "dual_button_press", "seed": -1})
    body = r.json()
    assert r.status_code == 422 and body["detail"] == "seed: must be ≥ 0", body
    assert body["field"] == "body.seed" and body["errors"] == [{"loc": ["body", "seed"], "msg": "must be ≥ 0"}]
    assert "Input should" not in r.text


def test_several_fields_each_named_in_words(lab):
    r = lab.post("/jobs", {"task": "dual_button_press", "seed": "x", "stages": []})
    detail = r.json()["detail"]
    assert "seed: must be a whole number" in detail and "stages: must have at least 1 item(s)" in detail, detail
    r = lab.get("/trials?limit=0")
    assert r.status_code == 422 and r.json()["detail"].startswith("limit: must be ≥ 1"), r.text
    r = lab.post("/users", {"role": "viewer"}, role="admin")
    assert r.json()["detail"] == "name: is required", r.text


def test_types_without_a_phrase_keep_pydantic_message_as_must():
    assert in_words({"type": "enum", "loc": ("body", "role"), "msg": "Input should be 'a' or 'b'"}) == \
        "role: must be 'a' or 'b'"
    assert in_words({"type": "value_error", "loc": ("body", "trials", 2, "uid"), "msg": "bad uid"}) == \
        "trials[2].uid: bad uid"
