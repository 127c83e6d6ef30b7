"""Issue 23, acceptance: schemathesis over the whole API, as admin, on SQLite and (``.ci/run``) PostgreSQL.

Every operation gets generated requests, valid and invalid ones (a fixed seed: ``derandomize``), then a stateful run follows the
links schemathesis infers between operations (an id that one response returns, fed to the next call).
Checks: no 5xx, statuses, content types and bodies that match the documented schema. Bounded: at most
``FUZZ_EXAMPLES`` requests per operation and ``FUZZ_STEPS`` stateful steps (about two minutes in all on a
busy 2-core machine); ``FARDP_FUZZ_EXAMPLES`` raises it for a longer hunt.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

schemathesis = pytest.importorskip("schemathesis", reason="schemathesis is in the dev extra: pip install -e '.[dev]'")
from hypothesis import HealthCheck, Phase, settings  # noqa: E402
from hypothesis.errors import Unsatisfiable  # noqa: E402
from schemathesis import GenerationMode  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (content_type_conformance, response_schema_conformance,  # noqa: E402
                                               status_code_conformance)
from sqlalchemy import update  # noqa: E402

from backend.auth.models import ApiToken, User  # noqa: E402
from lab_helpers import Lab, b64, trial  # noqa: E402

FUZZ_EXAMPLES = int(os.environ.get("FARDP_FUZZ_EXAMPLES", "20"))
FUZZ_STEPS = int(os.environ.get("FARDP_FUZZ_STEPS", "200"))
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]
SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck),
                phases=[Phase.explicit, Phase.generate])


SEEDED_TRIAL_UID = "fuzz-seeded-trial"


def _seed(lab) -> None:
    """One of everything, so that generated ids sometimes hit a row. Deterministic (a fixed uid), so that every
    scenario of the stateful run starts from the same rows with the same ids."""
    exp = lab.post("/experiments", {"name": "fuzz"}).json()["id"]
    tr = trial(experiment_id=exp, channels=2, n=300, uid=SEEDED_TRIAL_UID)
    tr["traces"].append({"channel": "t_explicit", "values": b64(np.arange(10.0)), "t": b64(np.arange(10.0) / 10)})
    tid = lab.post("/trials", tr).json()["trial"]["id"]
    lab.post(f"/trials/{tid}/annotations", {"outcome": "failure", "failure_category": "timeout", "lane": "left",
                                              "confirm_override": True})
    lab.post("/jobs", {"task": "dual_button_press", "stages": ["demos"], "experiment_id": exp})


def _reset(lab) -> None:
    """Back to the seeded lab, ids included. Hypothesis replays and de-duplicates choice sequences, and a stateful
    rule is only drawable when an earlier response filled its bundle ("POST /experiments -> 201"): if rows from
    an earlier scenario change a status (a unique name taken, an id that now exists), the same choices draw
    different rules and hypothesis reports FlakyStrategyDefinition. So every scenario starts from the same rows."""
    from sqlalchemy import delete, func, select, text

    from backend.auth.models import User
    from backend.models import Base

    keep_users, keep_tokens = lab.seed_user_ids, lab.admin_token_ids
    with lab.app.state.session_factory() as s:
        postgres = s.get_bind().dialect.name == "postgresql"
        auth_tables = {"users", "api_tokens"}
        data_tables = [t for t in Base.metadata.sorted_tables if t.name not in auth_tables]
        if postgres:
            s.execute(text("TRUNCATE " + ", ".join(t.name for t in data_tables) + " RESTART IDENTITY CASCADE"))
        else:
            for t in reversed(data_tables):
                s.execute(t.delete())
        s.execute(delete(ApiToken).where(ApiToken.id.not_in(keep_tokens)))
        s.execute(delete(User).where(User.id.not_in(keep_users)))
        if postgres:  # ids handed out next must not depend on what earlier scenarios created
            for table, model in (("users", User), ("api_tokens", ApiToken)):
                top = s.execute(select(func.max(model.id))).scalar_one()
                s.execute(text(f"SELECT setval(pg_get_serial_sequence('{table}', 'id'), :v)"), {"v": top})
        # SQLite (no AUTOINCREMENT in the models) hands out max(id) + 1, so emptied tables start over by themselves
        s.commit()
    _unrevoke(lab)
    _seed(lab)


@pytest.fixture
def fuzz_lab(db_url, tmp_path):
    lab = Lab(db_url, tmp_path, events_max_s=0.2, events_poll_s=0.05, max_raw_points=5000)
    with lab.app.state.session_factory() as s:
        from backend.auth.models import User

        lab.admin_token_ids = [t.id for t in s.query(ApiToken).all()]
        lab.seed_user_ids = [u.id for u in s.query(User).all()]
    _seed(lab)
    return lab


def _unrevoke(lab) -> None:
    """The fuzzer may DELETE /tokens/{id} of its own token; give the lab's tokens back so it goes on."""
    with lab.app.state.session_factory() as s:
        s.execute(update(ApiToken).where(ApiToken.id.in_(lab.admin_token_ids)).values(revoked_at=None))
        s.commit()


@pytest.fixture
def api_schema(fuzz_lab):
    return schemathesis.openapi.from_asgi("/api/v1/openapi.json", fuzz_lab.app)


def _operations(api_schema):
    return [r.ok() for r in api_schema.get_all_operations()]


@pytest.mark.slow
def test_every_operation_no_server_error_and_matches_its_schema(api_schema, fuzz_lab):
    # One Hypothesis run per operation (``APIOperation.as_strategy``); every failure is collected, so one
    # run reports all of them rather than the first.
    from hypothesis import given

    headers = fuzz_lab.h("admin")
    failures, calls = {}, {"n": 0}
    operations = _operations(api_schema)
    assert len(operations) >= 30  # all of the API, not a part of it
    for op, mode in [(op, mode) for op in operations for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)]:
        @given(case=op.as_strategy(generation_mode=mode))
        @settings(max_examples=FUZZ_EXAMPLES, **SETTINGS)
        def run(case):
            calls["n"] += 1
            try:
                case.call_and_validate(headers=headers, checks=CHECKS)
            finally:
                _unrevoke(fuzz_lab)

        try:
            run()
        except Unsatisfiable:
            pass  # nothing invalid to send (GET /me has no parameters to break)
        except Exception as e:  # noqa: BLE001 - collect, report all at the end
            failures[f"{op.label} ({mode.value})"] = f"{type(e).__name__}: {e}"[:1500]
    print(f"schemathesis: {len(operations)} operations, {calls['n']} requests, {len(failures)} failing")
    assert not failures, "\n\n".join(f"{k}\n{v}" for k, v in failures.items())


@pytest.mark.slow
def test_stateful_links_no_server_error_and_match_the_schema(api_schema, fuzz_lab):
    base = api_schema.as_state_machine()
    headers = fuzz_lab.h("admin")
    calls: list[str] = []

    class Workflow(base):
        def get_call_kwargs(self, case):
            return {"headers": headers}

        def validate_response(self, response, case, additional_checks=None, **kwargs):
            calls.append(f"{case.method} {case.path} {response.status_code}")
            _unrevoke(fuzz_lab)
            case.validate_response(response, checks=CHECKS, transport_kwargs=kwargs or None)

        def setup(self):
            _reset(fuzz_lab)

    links = api_schema.statistic.transitions.total
    Workflow.run(settings=settings(max_examples=max(FUZZ_STEPS // 10, 1), stateful_step_count=10, **SETTINGS))
    print(f"schemathesis stateful: {links} links, {len(calls)} calls")
    assert links > 0 and len(calls) >= FUZZ_STEPS // 2
