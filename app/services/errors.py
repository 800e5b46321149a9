"""Errors raised by :mod:`app.services`; each names the offending input in ``field``.

The web layer maps them to HTTP: :class:`InvalidInput` → 422, :class:`NotFound` → 404,
:class:`Forbidden` → 403, :class:`Conflict` → 409, :class:`TooLarge` → 413.
``collector.geometry.PoseError`` (also a ``ValueError`` with ``field``) → 422.
"""

from __future__ import annotations


class ServiceError(Exception):
    status_code = 400

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(f"{field}: {message}" if field else message)
        self.field = field
        self.reason = message


class InvalidInput(ServiceError, ValueError):
    status_code = 422


class NotFound(ServiceError, LookupError):
    status_code = 404


class Forbidden(ServiceError, PermissionError):
    status_code = 403


class Conflict(ServiceError):
    status_code = 409


class TooLarge(InvalidInput):
    status_code = 413


def retry_on_integrity(fn, attempts: int = 3):
    """Call ``fn()``; on a unique-constraint race (IntegrityError) call it again.

    Under PostgreSQL's READ COMMITTED two transactions may both find "no row yet" and
    insert; the loser's retry then finds the winner's row. (SQLite serialises writers
    with BEGIN IMMEDIATE, so the race cannot happen there.)
    """
    from sqlalchemy.exc import IntegrityError

    for i in range(attempts):
        try:
            return fn()
        except IntegrityError:
            if i == attempts - 1:
                raise
    raise AssertionError("unreachable")  # pragma: no cover
