"""Table exports: any list of rows with named columns as a CSV or JSON download. Every export of the lab goes
through here (results tables, trial lists, comparisons, groups), so they all share one format and one set of
guards:

- CSV by the standard library's writer with the columns in order (a value that is a list or a dict is
  written as JSON; None as an empty field); JSON as a list of objects with the same keys in the same order.
- The body is streamed: ``rows`` may be a lazy iterator (the trial export reads its rows from a database
  cursor), and what is sent is produced a chunk at a time, so a 200 MB export takes no more memory than one
  chunk and one batch of rows.
- Spreadsheet formulas are defused as OWASP recommends (:func:`csv_cell`).
- Exports running at once are capped per user and in all (:mod:`backend.slots`); beyond, a 429.
"""
from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Literal

import anyio
import anyio.to_thread
from fastapi import Query, Request
from fastapi.responses import Response, StreamingResponse

from backend import slots

ExportFormat = Literal["csv", "json"]
MAX_EXPORT_ROWS = 100_000  # a larger export is refused (narrow the filters)
CHUNK_BYTES = 64 * 1024  # the body is sent in pieces of about this size

FORMAT_QUERY = Query("csv", description="csv (a header row, then one line per row) or json (a list of objects)")

# OWASP's CSV injection guidance: a cell that starts with one of these is read as a formula by Excel,
# LibreOffice or Google Sheets (tab and carriage return too, as some of them strip them first).
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
# A plain decimal number cannot be a formula; a text cell holding one ("-2.5") is left as it is.
PLAIN_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")


def responses(what: str) -> dict:
    """The OpenAPI ``responses`` entry of an export endpoint: one 200 in either media type, or a 429."""
    return {200: {"description": f"{what}, as an attachment",
                  "content": {"text/csv": {"schema": {"type": "string"}},
                              "application/json": {"schema": {"type": "array", "items": {"type": "object"}}}}},
            429: {"description": "too many exports running at once (for this user or in all); try again shortly"}}


def csv_cell(value):
    """One CSV field. Numbers stay numbers (a ``-2.5`` rate is not touched); text that a spreadsheet would
    evaluate (it starts with ``= + - @``, a tab or a carriage return, and is not a plain number) gets a
    leading single quote, and the writer quotes every text field (``csv.QUOTE_NONNUMERIC``), so the quote
    shows as text and the cell's own quotes and commas cannot close it."""
    if value is None:
        return ""
    if isinstance(value, (dict, list, tuple)):
        value = json.dumps(value, separators=(",", ":"))
    if isinstance(value, str) and value.startswith(FORMULA_START) and not PLAIN_NUMBER.fullmatch(value):
        return "'" + value
    return value


def _chunked(pieces: Iterable[str]) -> Iterator[bytes]:
    buf, size = [], 0
    for piece in pieces:
        buf.append(piece)
        size += len(piece)
        if size >= CHUNK_BYTES:
            yield "".join(buf).encode()
            buf, size = [], 0
    if buf:
        yield "".join(buf).encode()


def csv_lines(rows: Iterable[dict], columns: Sequence[str]) -> Iterator[str]:
    """The CSV text of ``rows``, one line at a time (the header first)."""
    buf = io.StringIO()
    header = csv.writer(buf, lineterminator="\n")  # the column names: plain, as every CSV reader expects
    writer = csv.writer(buf, lineterminator="\n", quoting=csv.QUOTE_NONNUMERIC)

    def line(cells, by=writer) -> str:
        by.writerow(cells)
        text = buf.getvalue()
        buf.seek(0)
        buf.truncate()
        return text

    try:
        yield line(columns, header)
        for row in rows:
            yield line([csv_cell(row.get(c)) for c in columns])
    finally:
        _close(rows)


def json_pieces(rows: Iterable[dict], columns: Sequence[str]) -> Iterator[str]:
    """A JSON list of objects (keys in ``columns`` order), one object at a time."""
    try:
        yield "["
        for i, row in enumerate(rows):
            yield ("," if i else "") + json.dumps({c: row.get(c) for c in columns}, default=str, allow_nan=False)
        yield "]"
    finally:
        _close(rows)


def _close(rows) -> None:
    """Close a lazy row source (a generator over a database cursor) as soon as its export ends."""
    close = getattr(rows, "close", None)
    if close is not None:
        close()


def slots_of(app) -> slots.Slots:
    """The app's export slots (``FARDP_EXPORT_MAX_PER_USER``, ``FARDP_EXPORT_MAX_CONCURRENT``)."""
    return slots.of(app, "export", lambda settings: slots.Slots(
        "export", settings.export_max_per_user, settings.export_max_concurrent, "FARDP_EXPORT_MAX_PER_USER",
        "FARDP_EXPORT_MAX_CONCURRENT"))


class ExportResponse(StreamingResponse):
    """A streamed download that frees its export slot when the response ends, however it ends (sent in
    full, client gone, error), and closes its row source (a database cursor) with it."""

    def __init__(self, pieces: Iterator[str], release: Callable[[], None], media_type: str, headers: dict):
        self._pieces, self._release = pieces, release
        super().__init__(_chunked(pieces), media_type=media_type, headers=headers)

    async def __call__(self, scope, receive, send):
        try:
            await super().__call__(scope, receive, send)
        finally:
            self._release()
            with anyio.CancelScope(shield=True):  # closing the cursor's session is I/O: off the event loop
                await anyio.to_thread.run_sync(self._close_pieces)

    def _close_pieces(self) -> None:
        try:
            self._pieces.close()
        except ValueError:  # still running in another worker thread: it is closed when collected
            pass


def table_response(request: Request, user_id: int, rows: Iterable[dict], columns: Sequence[str],
                   fmt: ExportFormat, filename: str) -> Response:
    """``rows`` (dicts, or a lazy iterator of them; keys outside ``columns`` are left out) as a streamed
    download named ``filename.<fmt>``, in one of ``user_id``'s export slots."""
    release = slots_of(request.app).take(user_id)
    pieces, media = (csv_lines(rows, columns), "text/csv; charset=utf-8") if fmt == "csv" else \
        (json_pieces(rows, columns), "application/json")
    return ExportResponse(pieces, release, media,
                          headers={"Content-Disposition": f'attachment; filename="{filename}.{fmt}"'})
