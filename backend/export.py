"""Table exports: any list of rows with named columns as a CSV or JSON download. Every export of the lab goes
through here (results tables, trial lists, and any later table such as a comparison), so they all share one
format: CSV by the standard library's writer with the columns in order (a value that is a list or a dict is
written as JSON; None as an empty field), JSON as a list of objects with the same keys in the same order."""
from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Sequence
from typing import Literal

from fastapi import Query
from fastapi.responses import Response

ExportFormat = Literal["csv", "json"]
MAX_EXPORT_ROWS = 100_000  # a larger export is refused (narrow the filters) rather than built in memory

FORMAT_QUERY = Query("csv", description="csv (a header row, then one line per row) or json (a list of objects)")


def responses(what: str) -> dict:
    """The OpenAPI ``responses`` entry of an export endpoint: one 200 in either media type."""
    return {200: {"description": f"{what}, as an attachment",
                  "content": {"text/csv": {"schema": {"type": "string"}},
                              "application/json": {"schema": {"type": "array", "items": {"type": "object"}}}}}}


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, separators=(",", ":"))
    return value


def to_csv(rows: Iterable[dict], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def to_json(rows: Iterable[dict], columns: Sequence[str]) -> str:
    return json.dumps([{c: row.get(c) for c in columns} for row in rows], default=str, allow_nan=False)


def table_response(rows: Iterable[dict], columns: Sequence[str], fmt: ExportFormat, filename: str) -> Response:
    """``rows`` (dicts; keys outside ``columns`` are left out) as a download named ``filename.<fmt>``."""
    body, media = (to_csv(rows, columns), "text/csv; charset=utf-8") if fmt == "csv" else \
        (to_json(rows, columns), "application/json")
    return Response(body, media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="{filename}.{fmt}"'})
