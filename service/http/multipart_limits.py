"""Bounds of a multipart body's framing, checked before the parser sees a byte.

RFC 2046, section 5.1.1: a boundary is 1 to 70 characters (``bchars``). python-multipart takes
any length, and a boundary of thousands of characters makes every part search that long; it is
refused with 400 instead.
"""

from __future__ import annotations

from starlette.exceptions import HTTPException

#: Longest multipart boundary, characters (RFC 2046, section 5.1.1).
MAX_BOUNDARY_CHARS = 70


def check_boundary(boundary: bytes) -> None:
    """Refuse a boundary longer than :data:`MAX_BOUNDARY_CHARS` (400, with a ``detail``)."""
    if len(boundary) > MAX_BOUNDARY_CHARS:
        raise HTTPException(400, f"the multipart boundary is {len(boundary)} characters long; "
                                 f"RFC 2046 allows at most {MAX_BOUNDARY_CHARS}; send the body "
                                 "with a multipart client (curl -F, requests files=, a browser "
                                 "form)")
