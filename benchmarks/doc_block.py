"""A generated block of a Markdown page: the text from a begin marker line through the first end marker after it,
which a report script writes (``--write``) and its test regenerates from committed files (docs/results.md,
docs/replicates.md, docs/physics_shift.md). The block a report makes holds both markers."""
from __future__ import annotations


def _bounds(doc: str, begin: str, end: str) -> tuple[int, int]:
    start = doc.find(begin)
    stop = doc.find(end, start + len(begin)) if start >= 0 else -1
    if stop < 0:
        raise SystemExit(f"the document has no block opened by {begin!r} and closed by {end!r}: add the two lines "
                         "where the report goes")
    return start, stop + len(end)


def current(doc: str, begin: str, end: str) -> str:
    """The block as the page holds it, both markers included."""
    start, stop = _bounds(doc, begin, end)
    return doc[start:stop]


def replace(doc: str, block: str, begin: str, end: str) -> str:
    """The page with its block replaced by ``block``."""
    start, stop = _bounds(doc, begin, end)
    return doc[:start] + block.rstrip("\n") + doc[stop:]
