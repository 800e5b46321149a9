"""Which pairs an export contains.

A pair is exported when it is **not soft-deleted** (``GraspPair.deleted_at IS NULL``) and
matches every given filter:

* ``objects`` — the capture's object name is one of these;
* ``categories`` — the object's category is one of these;
* ``operators`` — the name of the operator who saved the pair is one of these;
* ``since`` ≤ ``GraspPair.created_at`` < ``until`` (UTC; a naive time is taken as UTC);
* ``success_only`` — the pair's latest trial (highest ``created_at``, then id) has
  outcome ``"success"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from app.dataset_io.schema import DatasetIOError


@dataclass(frozen=True)
class ExportFilters:
    objects: tuple[str, ...] = ()
    categories: tuple[str, ...] = ()
    operators: tuple[str, ...] = ()
    since: datetime | None = None
    until: datetime | None = None
    success_only: bool = False

    def to_dict(self) -> dict:
        """JSON form, written into the export's manifest and dataset card."""
        return {
            "objects": list(self.objects),
            "categories": list(self.categories),
            "operators": list(self.operators),
            "since": self.since.isoformat() if self.since else None,
            "until": self.until.isoformat() if self.until else None,
            "success_only": self.success_only,
        }

    def is_empty(self) -> bool:
        return not (self.objects or self.categories or self.operators or self.since
                    or self.until or self.success_only)


def parse_time(value: str | datetime | None, field_name: str = "time") -> datetime | None:
    """An ISO 8601 date or date-time as an aware UTC datetime (naive = UTC)."""
    if value is None or value == "":
        return None
    if isinstance(value, datetime):
        dt = value
    else:
        text = str(value).strip()
        if text.endswith("Z"):
            text = text[:-1] + "+00:00"
        try:
            dt = datetime.fromisoformat(text)
        except ValueError:
            raise DatasetIOError(
                f"{field_name}: {value!r} is not an ISO 8601 date or date-time "
                "(e.g. 2026-12-01 or 2026-12-01T14:30:00Z)"
            ) from None
    if dt.tzinfo is None:
        return dt.replace(tzinfo=UTC)
    return dt.astimezone(UTC)


def make_filters(
    objects=(), categories=(), operators=(), since=None, until=None, success_only=False
) -> ExportFilters:
    """Build and check :class:`ExportFilters` (categories must be known, since < until)."""
    from db.models import CATEGORY_VALUES

    cats = tuple(categories or ())
    for c in cats:
        if c not in CATEGORY_VALUES:
            raise DatasetIOError(
                f"category: {c!r} is not one of {', '.join(CATEGORY_VALUES)}"
            )
    s = parse_time(since, "since")
    u = parse_time(until, "until")
    if s is not None and u is not None and s >= u:
        raise DatasetIOError(f"since ({s.isoformat()}) must be before until ({u.isoformat()})")
    return ExportFilters(
        objects=tuple(objects or ()),
        categories=cats,
        operators=tuple(operators or ()),
        since=s,
        until=u,
        success_only=bool(success_only),
    )
