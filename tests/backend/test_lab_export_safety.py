"""Issue 43: exports defuse spreadsheet formulas (OWASP's CSV injection advice), stream from a database
cursor instead of building the file in memory, and only a few run at once (429 beyond)."""
from __future__ import annotations

import asyncio
import csv
import io
import json
import uuid

import pytest
from sqlalchemy import event, insert

from backend.auth.models import User
from backend import export
from backend.trials import service as trials_service
from backend.trials.models import Trial
from lab_helpers import Lab, trial


@pytest.fixture
def lab(sqlite_url, tmp_path):
    return Lab(sqlite_url, tmp_path)


def _rows(r) -> list[dict]:
    assert r.status_code == 200, r.text
    return list(csv.DictReader(io.StringIO(r.text)))


# -- formulas -----------------------------------------------------------------------------------------------
def test_text_that_a_spreadsheet_would_evaluate_is_quoted_numbers_are_not():
    rows = [{"rate": -2.5, "k": 3, "text": "-2.5", "f": "-1+2", "at": "@SUM(A1)", "eq": '=HYPERLINK("x","y")',
             "tab": "\t=1", "cr": "\r=1", "plus": "+cmd|' /C calc'!A0", "plain": "fardp", "none": None}]
    text = "".join(export.csv_lines(rows, list(rows[0])))
    line = text.splitlines()[1]
    # a number stays a number (unquoted), a text number stays as it is (quoted: text); the rest gets a '
    assert line.startswith('-2.5,3,"-2.5","\'-1+2","\'@SUM(A1)","\'=HYPERLINK(""x"",""y"")"'), line
    parsed = next(csv.DictReader(io.StringIO(text)))
    for key in ("f", "at", "eq", "tab", "cr", "plus"):
        assert parsed[key] == "'" + rows[0][key], key
    assert (parsed["plain"], parsed["none"], parsed["rate"]) == ("fardp", "", "-2.5")
    assert not any(v.startswith(export.FORMULA_START) and v not in ("-2.5",) for v in parsed.values())


def test_trial_export_quotes_formulas_in_uids_and_abort_reasons(lab):
    body = trial(uid="-cmd_calc_0001", abort_reason="=HYPERLINK(\"http://evil\",\"x\")", outcome="aborted")
    assert lab.post("/trials", body).status_code == 201, lab.post("/trials", body).text
    lab.post("/trials", trial(uid="plain_uid_0002", abort_reason="@SUM(1+1)*cmd"))
    rows = {r["uid"]: r for r in _rows(lab.get("/trials/export?sort=id"))}
    assert set(rows) == {"'-cmd_calc_0001", "plain_uid_0002"}
    assert rows["'-cmd_calc_0001"]["abort_reason"] == "'=HYPERLINK(\"http://evil\",\"x\")"
    assert rows["plain_uid_0002"]["abort_reason"] == "'@SUM(1+1)*cmd"
    # JSON is not a spreadsheet: it keeps the values as they are
    assert {t["uid"] for t in lab.get("/trials/export?format=json").json()} == {"-cmd_calc_0001", "plain_uid_0002"}


def test_compare_and_tables_exports_quote_formulas_in_names(lab):
    a = lab.post("/experiments", {"name": "=1+2 evil"}).json()["id"]
    b = lab.post("/experiments", {"name": "+baseline"}).json()["id"]
    lab.post("/trials", trial(experiment_id=a))
    lab.post("/trials", trial(experiment_id=b))
    rows = _rows(lab.get(f"/compare/export?experiments={a},{b}&table=success"))
    assert {r["label"] for r in rows} == {"'=1+2 evil · fardp", "'+baseline · fardp"}
    groups = _rows(lab.get("/results/groups/export?group_by=experiment,method"))
    assert all(not v.startswith(("=", "+", "@")) for r in groups for v in r.values())
    tables = lab.get("/results/tables/export").text
    assert "\n=" not in tables and ",=" not in tables


# -- streaming ----------------------------------------------------------------------------------------------
def _store(lab, n: int, info_bytes: int) -> None:
    pad = "x" * info_bytes
    with lab.app.state.session_factory() as s:
        s.execute(insert(Trial), [dict(uid=uuid.uuid4().hex, task="dual_button_press", method="fardp", source="sim",
                                       outcome="success", eff_outcome="success", duration_s=1.0, info={"pad": pad},
                                       config={}, annotation_count=0) for _ in range(n)])
        s.commit()


def _asgi_get(app, path: str, query: str, token: str, disconnect_after: int | None = None,
              on_send=lambda message: None) -> list[dict]:
    """Drive the app as a server would, recording every message it sends (TestClient buffers the body)."""
    sent: list[dict] = []

    async def run():
        requested, gone = False, asyncio.Event()

        async def receive():
            nonlocal requested
            if not requested:
                requested = True
                return {"type": "http.request", "body": b"", "more_body": False}
            await gone.wait()
            return {"type": "http.disconnect"}

        async def send(message):
            on_send(message)
            sent.append(message)
            bodies = sum(1 for m in sent if m["type"] == "http.response.body")
            if disconnect_after is not None and bodies >= disconnect_after:
                gone.set()
                await asyncio.sleep(0.05)

        scope = {"type": "http", "asgi": {"version": "3.0", "spec_version": "2.3"}, "http_version": "1.1",
                 "method": "GET", "scheme": "http", "path": path, "raw_path": path.encode(), "root_path": "",
                 "query_string": query.encode(), "client": ("127.0.0.1", 1), "server": ("test", 80),
                 "headers": [(b"host", b"test"), (b"authorization", f"Bearer {token}".encode())]}
        await asyncio.wait_for(app(scope, receive, send), 60)

    asyncio.run(run())
    return sent


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_the_trial_export_streams_from_a_cursor_not_from_memory(lab, fmt):
    total = 20 * trials_service.EXPORT_BATCH
    _store(lab, total, 4_000)
    loaded, at_first_byte = [], []

    def on_send(message):
        if message["type"] == "http.response.body" and message.get("body") and not at_first_byte:
            at_first_byte.append(len(loaded))

    listener = lambda target, context: loaded.append(1)  # noqa: E731 - one ORM load event per trial read
    event.listen(Trial, "load", listener)
    try:
        sent = _asgi_get(lab.app, "/api/v1/trials/export", f"format={fmt}&sort=id", lab.tokens["viewer"],
                         on_send=on_send)
    finally:
        event.remove(Trial, "load", listener)
    assert sent[0]["status"] == 200
    chunks = [m["body"] for m in sent if m["type"] == "http.response.body" and m.get("body")]
    # many bounded pieces, not one body ...
    assert len(chunks) > 10 and max(map(len, chunks)) < 2 * export.CHUNK_BYTES + 10_000
    text = b"".join(chunks).decode()
    count = len(list(csv.DictReader(io.StringIO(text)))) if fmt == "csv" else len(json.loads(text))
    assert count == total == len(loaded)
    # ... and the first went out when only the cursor's first batches had been read
    assert at_first_byte[0] <= 2 * trials_service.EXPORT_BATCH < total, at_first_byte


def test_a_client_that_goes_away_frees_its_export_slot_and_its_cursor(lab, monkeypatch):
    _store(lab, 20 * trials_service.EXPORT_BATCH, 4_000)
    closed, rows_of = [], trials_service.export_rows

    def watched(*args):
        try:
            yield from rows_of(*args)
        finally:
            closed.append(True)

    monkeypatch.setattr(trials_service, "export_rows", watched)
    sent = _asgi_get(lab.app, "/api/v1/trials/export", "format=csv", lab.tokens["viewer"], disconnect_after=2)
    bodies = [m for m in sent if m["type"] == "http.response.body"]
    assert bodies and bodies[-1].get("more_body", False)  # it was cut off, not finished
    assert export.slots_of(lab.app).running() == 0
    assert closed == [True]  # the rows' session ended with the response, not whenever it is collected


# -- how many at once ---------------------------------------------------------------------------------------
def _user_id(lab, role) -> int:
    with lab.app.state.session_factory() as s:
        return s.query(User).filter_by(name=f"{role}-user").one().id


def test_exports_running_at_once_are_capped_per_user_and_in_all(sqlite_url, tmp_path):
    lab = Lab(sqlite_url, tmp_path, export_max_per_user=1, export_max_concurrent=2)
    lab.post("/trials", trial())
    slots = export.slots_of(lab.app)
    release_viewer = slots.take(_user_id(lab, "viewer"))  # one of the viewer's downloads still running
    r = lab.get("/trials/export")
    assert r.status_code == 429 and "FARDP_EXPORT_MAX_PER_USER" in r.json()["detail"], r.text
    assert lab.get("/results/tables/export").status_code == 429  # every export shares the slots
    assert lab.get("/trials/export", role="admin").status_code == 200  # another user is not held up
    release_admin = slots.take(_user_id(lab, "admin"))
    r = lab.get("/trials/export", role="annotator")
    assert r.status_code == 429 and "FARDP_EXPORT_MAX_CONCURRENT" in r.json()["detail"]
    release_viewer()
    release_admin()
    assert lab.get("/trials/export").status_code == 200
    assert slots.running() == 0  # a finished download gives its slot back
