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


def test_role_rules_shared_by_the_cli_and_the_api(lab):
    """The users page's API and ``fardp-lab token`` use the same service functions: the last admin keeps its
    role, a role change is explicit, and a user's tokens are listed (never the token itself)."""
    admin_id = next(u["id"] for u in lab.get("/users", role="admin").json() if u["role"] == "admin")
    r = lab.client.patch(f"/api/v1/users/{admin_id}", json={"role": "viewer"}, headers=lab.h("admin"))
    assert r.status_code == 409 and "only admin" in r.json()["detail"], r.text
    bob = lab.post("/users", {"name": "bob", "role": "annotator"}, role="admin").json()
    r = lab.client.patch(f"/api/v1/users/{bob['user']['id']}", json={"role": "admin"}, headers=lab.h("admin"))
    assert r.status_code == 200 and r.json()["role"] == "admin"
    tokens = lab.client.get(f"/api/v1/users/{bob['user']['id']}/tokens", headers=lab.h("annotator"))
    assert tokens.status_code == 403
    from backend.auth import service

    with lab.app.state.session_factory() as s:
        with pytest.raises(Exception) as refused:
            service.token_for_name(s, "bob", "viewer", change_role=False)
        assert refused.value.status == 409
        _, said, token = service.token_for_name(s, "bob", "viewer", change_role=True)
        assert said == "changed the role of user 'bob' from admin to viewer" and token.startswith("fardp_")
