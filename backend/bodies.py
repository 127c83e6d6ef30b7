"""Big JSON bodies are decoded and validated in a worker thread, not on the event loop.

FastAPI decodes and validates a body parameter in the event loop's own thread: a 40 MB trial with its
traces as JSON lists keeps the loop busy for about a second, and every other request waits that long. A route
that takes big bodies declares ``body: Annotated[Model, json_body(Model)]`` (after its auth dependency, so
a viewer's body is never parsed) and ``openapi_extra=documented(Model)``; ``app._openapi`` adds the models
to the schema's components. A 422 has the same form as FastAPI's own (``body.<field>: <message>``).
The size cap stays where it was (``backend.limits.BodySizeLimit``, in front of every request).

A thread alone was not enough: CPython hands the GIL to another thread between bytecodes, and the C JSON
decoder building the floats of a 40 MB number list held it throughout (measured: the loop still waited 0.9 s). Numbers are therefore converted by Python-level ``parse_float``/``parse_int`` hooks, at
which the interpreter can switch to the loop (measured: the loop waits 0.03 s at most; the decode is about 40%
slower). Base64 traces, the fast encoding, are one long string each and decode in milliseconds either way.
"""
from __future__ import annotations

import email.message
import json

from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError
from starlette.concurrency import run_in_threadpool

DOCUMENTED: dict[str, type[BaseModel]] = {}  # request models that only ``openapi_extra`` names


def json_body(model: type[BaseModel]):
    """A dependency that reads the body, then decodes and validates it as ``model`` in a worker thread."""

    async def parse(request: Request) -> BaseModel:
        raw = await request.body()  # receiving is I/O: the loop serves other requests between chunks
        return await run_in_threadpool(_decode, model, raw, request.headers.get("content-type"))

    return Depends(parse)


def documented(model: type[BaseModel]) -> dict:
    """``openapi_extra`` for a route whose body comes from :func:`json_body`: the schema shows it as usual."""
    DOCUMENTED[model.__name__] = model
    return {"requestBody": {"required": True, "content": {
        "application/json": {"schema": {"$ref": f"#/components/schemas/{model.__name__}"}}}}}


def add_components(components: dict) -> None:
    """Put the :data:`DOCUMENTED` models (and the models they use) into the OpenAPI components."""
    for name, model in DOCUMENTED.items():
        schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
        for sub, sub_schema in schema.pop("$defs", {}).items():
            components.setdefault(sub, sub_schema)
        components[name] = schema


def _decode(model: type[BaseModel], raw: bytes, content_type: str | None) -> BaseModel:
    if not raw:
        raise _invalid("missing", ("body",), "Field required")
    if content_type and not _is_json(content_type):
        raise _invalid("content_type", ("body",), f"expected Content-Type: application/json, not {content_type}")
    try:
        data = json.loads(raw, parse_float=_float, parse_int=_int)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        pos = getattr(e, "pos", getattr(e, "start", 0))
        raise _invalid("json_invalid", ("body", pos), "JSON decode error") from e
    except (ValueError, RecursionError) as e:  # an integer of more than 4300 digits, nesting too deep
        raise _invalid("json_invalid", ("body",), f"JSON decode error: {e}") from e
    try:
        return model.model_validate(data)
    except ValidationError as e:
        # the same locations as FastAPI's own body errors: "body.traces[0].values: ..."
        raise RequestValidationError([{**err, "loc": ("body", *err["loc"])}
                                      for err in e.errors(include_url=False)]) from e


def _float(text: str) -> float:
    return float(text)  # a Python frame: a point where the GIL can pass to the event loop (see above)


def _int(text: str) -> int:
    return int(text)


def _is_json(content_type: str) -> bool:
    message = email.message.Message()
    message["content-type"] = content_type
    subtype = message.get_content_subtype()
    return message.get_content_maintype() == "application" and (subtype == "json" or subtype.endswith("+json"))


def _invalid(kind: str, loc: tuple, msg: str) -> RequestValidationError:
    return RequestValidationError([{"type": kind, "loc": loc, "msg": msg}])
