"""One operator's station state machine — no viser, no browser; the panels only render it.

States (:class:`Stage`)::

    LOGGED_OUT ──login──▶ IDLE ──capture──▶ CAPTURED ──select──▶ SELECTED
                                   ▲                              │ nudge/reset/snap
                                   └──────────── capture ─────────┤ save/undo
                                                                  │ execute
                                                                  ▼
                                                              EXECUTED ──label──▶ SELECTED

Every method that changes data goes through ``app.services`` (validation, attribution,
transactions) and raises :class:`StationError` with a message for the operator when the
request is refused; in that case nothing is written. Bounds on the nudge are enforced
here (:mod:`app.operator.offsets`), not by the gizmo.

Guards:

* Login gate: every method but :meth:`login` raises ``StationError`` before login.
* Double save: a save of the very pose already saved for this proposal is refused (a
  double click sends two clicks); concurrent saves are serialised by a lock.
* Expired capture: a capture that was deleted, or is older than
  :data:`CAPTURE_TTL_S`, cannot be saved into or resumed.
"""

from __future__ import annotations

import enum
import logging
import random
import threading
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from app.operator.offsets import Offsets, offsets_between
from collector.geometry import Pose

log = logging.getLogger(__name__)

#: A capture older than this (seconds) is "expired": saving into it is refused.
CAPTURE_TTL_S = 12 * 3600.0
#: Lift height used for the animation when the robot backend reports no waypoints (m).
LIFT_HEIGHT = 0.10


class StationError(Exception):
    """A refused request; ``str(exc)`` is the operator-facing message."""

    def __init__(self, message: str, title: str = "Not done") -> None:
        super().__init__(message)
        self.title = title


class Stage(enum.Enum):
    LOGGED_OUT = "logged_out"
    IDLE = "idle"
    CAPTURED = "captured"
    SELECTED = "selected"
    EXECUTED = "executed"


@dataclass
class PreviewResult:
    """The CFM's prediction for the selected rigid grasp (or why there is none)."""

    status: str  # "ok" | "no_model" | "error"
    pose: Pose | None = None
    trajectory: np.ndarray | None = None  # (T, 7)
    model_version_id: int | None = None
    message: str = ""


@dataclass
class SavedPair:
    pair_id: int
    proposal_id: int
    soft_pose7: list[float]


@dataclass
class PendingTrial:
    """An executed attempt awaiting the operator's label."""

    trial_id: int
    pose_source: str  # rigid | cfm | manual (hidden in the UI while blind)
    blind: bool
    suggested: str | None
    waypoints: list[tuple[float, str, list[float]]]
    measurements: dict = field(default_factory=dict)


class CurrentCaptures:
    """Server-side map operator id → current capture id (what a reload resumes)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._by_operator: dict[int, int] = {}

    def get(self, operator_id: int) -> int | None:
        with self._lock:
            return self._by_operator.get(operator_id)

    def set(self, operator_id: int, capture_id: int | None) -> None:
        with self._lock:
            if capture_id is None:
                self._by_operator.pop(operator_id, None)
            else:
                self._by_operator[operator_id] = capture_id


def _services():
    from app import services

    return services


def _refusals() -> tuple[type[BaseException], ...]:
    """Exceptions that mean "request refused, nothing written" (services + PoseError)."""
    from app.services.errors import ServiceError

    return (ServiceError, ValueError, LookupError, PermissionError)


def _aware(ts: datetime) -> datetime:
    return ts if ts.tzinfo is not None else ts.replace(tzinfo=UTC)


class OperatorSession:
    """The state of one browser tab (one viser client) of one operator.

    ``ctx`` is the :class:`app.context.AppContext`; ``current`` the station-wide
    :class:`CurrentCaptures`; ``registry`` an ``app.registry.ModelRegistry`` or None;
    ``robot`` an object with ``execute(frame_or_spec, pose, gripper=...)`` or None (then
    the configured backend is created on first use).
    """

    def __init__(
        self,
        ctx: Any,
        current: CurrentCaptures | None = None,
        registry: Any = None,
        robot: Any = None,
        rng: random.Random | None = None,
    ) -> None:
        self.ctx = ctx
        self.current = current if current is not None else CurrentCaptures()
        self.registry = registry
        self._robot = robot
        self.rng = rng or random.Random()
        self.stage = Stage.LOGGED_OUT
        self.operator: Any = None
        self.capture: Any = None
        self.frame: Any = None
        self.proposals: list[Any] = []
        self.selected: int | None = None
        self.offsets = Offsets()
        self.preview: PreviewResult | None = None
        self.last_saved: SavedPair | None = None
        self.saved_history: list[SavedPair] = []
        self.pending: PendingTrial | None = None
        self.blind = False
        self._write_lock = threading.Lock()

    # ------------------------------------------------------------------ login
    def login(self, token: str) -> Any:
        """Accept the operator whose token this is; raise ``StationError`` otherwise."""
        from app.auth import authenticate
        from db.engine import read_session

        token = (token or "").strip()
        if not token:
            raise StationError("Enter your operator token.", "Login")
        with read_session(self.ctx.engine) as s:
            op = authenticate(s, token)
        if op is None or getattr(op, "disabled", False):
            raise StationError("That token is not valid.", "Login refused")
        self.operator = op
        self.stage = Stage.IDLE
        return op

    def logout(self) -> None:
        self.__init__(self.ctx, self.current, self.registry, self._robot, self.rng)  # type: ignore[misc]

    def _require_login(self) -> None:
        if self.operator is None:
            raise StationError("Log in first.", "Login")

    @property
    def is_admin(self) -> bool:
        return self.operator is not None and self.operator.role == "admin"

    # ------------------------------------------------------------------ capture
    def new_capture(self, object_name: str | None = None, seed: int | None = None) -> Any:
        """Capture a frame (configured camera), store it, run the proposer."""
        self._require_login()
        svc = _services()
        try:
            capture = svc.create_capture(self.ctx, self.operator, object_name=object_name, seed=seed)
        except _refusals() as exc:
            raise StationError(str(exc), "Capture failed") from None
        return self._load_capture(capture, run=True)

    def _load_capture(self, capture: Any, run: bool) -> Any:
        svc = _services()
        frame = svc.load_frame(self.ctx, capture)
        if run:
            proposals = svc.run_proposals(self.ctx, capture)
        else:
            proposals = self._stored_proposals(capture.id)
            if not proposals:
                proposals = svc.run_proposals(self.ctx, capture)
        self.capture, self.frame = capture, frame
        self.proposals = sorted(proposals, key=lambda p: p.rank)
        self.selected = None
        self.offsets = Offsets()
        self.preview = None
        self.last_saved = None
        self.pending = None
        self.stage = Stage.CAPTURED
        self.current.set(self.operator.id, capture.id)
        return capture

    def _stored_proposals(self, capture_id: int) -> list[Any]:
        from sqlmodel import select

        from db.engine import read_session
        from db.models import Proposal

        with read_session(self.ctx.engine) as s:
            return list(s.exec(select(Proposal).where(Proposal.capture_id == capture_id)).all())

    def resume(self) -> Any | None:
        """Reload the operator's current capture (after a page reload); None if there is none."""
        self._require_login()
        cid = self.current.get(self.operator.id)
        if cid is None:
            return None
        try:
            capture = self._fetch_live_capture(cid)
        except StationError:
            self.current.set(self.operator.id, None)
            return None
        return self._load_capture(capture, run=False)

    def _fetch_live_capture(self, capture_id: int) -> Any:
        from db.engine import read_session
        from db.models import Capture

        with read_session(self.ctx.engine) as s:
            capture = s.get(Capture, capture_id)
        if capture is None:
            raise StationError(f"Capture {capture_id} no longer exists; take a new capture.",
                               "Capture expired")
        age = (datetime.now(UTC) - _aware(capture.created_at)).total_seconds()
        if age > CAPTURE_TTL_S:
            raise StationError(
                f"Capture {capture_id} is {age / 3600:.1f} h old (limit "
                f"{CAPTURE_TTL_S / 3600:.0f} h); take a new capture.", "Capture expired")
        return capture

    # ------------------------------------------------------------------ selection
    def _require_capture(self) -> None:
        self._require_login()
        if self.capture is None:
            raise StationError("Take a capture first.", "No capture")

    def _require_selection(self) -> Any:
        self._require_capture()
        if self.selected is None:
            raise StationError("Select a proposal first.", "No selection")
        return self.proposals[self.selected]

    def select(self, index: int, preview: bool = True) -> Any:
        """Select proposal ``index`` (0 = best): offsets reset, preview recomputed (unless
        ``preview=False``: then the caller calls :meth:`refresh_preview` itself)."""
        self._require_capture()
        if not 0 <= index < len(self.proposals):
            raise StationError(f"No proposal #{index + 1} (there are {len(self.proposals)}).",
                               "No selection")
        self.selected = index
        self.offsets = Offsets()
        self.pending = None
        self.stage = Stage.SELECTED
        self.preview = None
        if preview:
            self.refresh_preview()
        return self.proposals[index]

    def select_next(self, step: int = 1, preview: bool = True) -> Any:
        self._require_capture()
        if not self.proposals:
            raise StationError("This capture has no proposals.", "No selection")
        start = -1 if self.selected is None and step > 0 else (self.selected or 0)
        return self.select((start + step) % len(self.proposals), preview=preview)

    @property
    def rigid_pose(self) -> Pose:
        return Pose.from_array7(self._require_selection().pose, "proposal.pose")

    # ------------------------------------------------------------------ nudging
    def set_offsets(self, offsets: Offsets) -> Offsets:
        """Apply a nudge, clipped into the bounds; returns what was applied."""
        self._require_selection()
        self.offsets = offsets.clamped()
        if self.stage == Stage.EXECUTED and self.pending is None:
            self.stage = Stage.SELECTED
        return self.offsets

    def set_field(self, name: str, value: float) -> Offsets:
        return self.set_offsets(self.offsets.with_field(name, value))

    def set_from_soft_pose(self, soft: Pose) -> Offsets:
        """Nudge so the soft pose matches ``soft`` (roll dropped, then clipped)."""
        return self.set_offsets(offsets_between(self.rigid_pose, soft))

    def reset(self) -> Offsets:
        return self.set_offsets(Offsets())

    @property
    def soft_pose(self) -> Pose:
        return self.offsets.apply(self.rigid_pose)

    # ------------------------------------------------------------------ preview
    def refresh_preview(self) -> PreviewResult | None:
        """Ask the registry for the CFM pose of the selected rigid grasp (never raises)."""
        if self.registry is None or self.selected is None or self.capture is None:
            self.preview = None
            return None
        try:
            from app.registry import NoActiveModel
        except ImportError:  # registry part not installed
            self.preview = PreviewResult("error", message="app.registry is not available")
            return self.preview
        rigid7 = self.rigid_pose.to_list()
        try:
            out = self.registry.preview(self.capture, rigid7)
            pose = Pose.from_array7(out["pose"], "preview.pose")
            traj = np.asarray(out.get("trajectory") or [out["pose"]], dtype=float).reshape(-1, 7)
            self.preview = PreviewResult("ok", pose, traj, out.get("model_version_id"))
        except NoActiveModel:
            self.preview = PreviewResult("no_model", message="no active model")
        except Exception as exc:  # a model that fails to load must not break the station
            log.warning("preview failed: %s", exc)
            self.preview = PreviewResult("error", message=f"{type(exc).__name__}: {exc}")
        return self.preview

    def snap_to_prediction(self) -> Offsets:
        self._require_selection()
        if self.preview is None or self.preview.status != "ok" or self.preview.pose is None:
            raise StationError("No prediction to snap to (no active model).", "Preview")
        return self.set_from_soft_pose(self.preview.pose)

    # ------------------------------------------------------------------ save / undo
    def save(self) -> Any:
        """Write a GraspPair (rigid → current soft pose); refuses duplicates and races."""
        proposal = self._require_selection()
        if not self._write_lock.acquire(blocking=False):
            raise StationError("A save is already in progress.", "Save ignored")
        try:
            self._fetch_live_capture(self.capture.id)
            soft7 = self.soft_pose.aligned_to(self.rigid_pose).tolist()
            last = self.last_saved
            if (last is not None and last.proposal_id == proposal.id
                    and np.allclose(last.soft_pose7, soft7, atol=1e-9)):
                raise StationError(f"This pose is already saved (pair {last.pair_id}).",
                                   "Save ignored")
            try:
                pair = _services().save_pair(self.ctx, self.capture.id, proposal.id, soft7,
                                             self.operator)
            except _refusals() as exc:
                raise StationError(str(exc), "Save refused") from None
            self.last_saved = SavedPair(pair.id, proposal.id, soft7)
            self.saved_history.append(self.last_saved)
            return pair
        finally:
            self._write_lock.release()

    def undo(self) -> Any:
        """Soft-delete the last pair this tab saved (GraspPair.deleted_at set)."""
        self._require_login()
        if not self.saved_history:
            raise StationError("Nothing to undo.", "Undo")
        with self._write_lock:
            last = self.saved_history[-1]
            try:
                # allow_own: undoing one's own save is not deleting others' data
                pair = _services().delete_pair(self.ctx, last.pair_id, self.operator,
                                               allow_own=True)
            except _refusals() as exc:
                raise StationError(str(exc), "Undo refused") from None
            self.saved_history.pop()
            self.last_saved = self.saved_history[-1] if self.saved_history else None
            return pair

    # ------------------------------------------------------------------ execute / label
    @property
    def robot(self) -> Any:
        if self._robot is None:
            from collector.robot import robot_from_settings

            self._robot = robot_from_settings(self.ctx.settings)
        return self._robot

    def execute(self, blind: bool | None = None) -> PendingTrial:
        """Run the robot on the current soft pose (or, blind, on rigid/CFM at random)."""
        proposal = self._require_selection()
        if self.pending is not None:
            raise StationError("Label the last attempt (Success / Failure) first.", "Execute")
        blind = self.blind if blind is None else blind
        self._fetch_live_capture(self.capture.id)
        model_version_id = None
        if blind:
            if self.preview is None or self.preview.status != "ok":
                raise StationError("Blind A/B needs an active model (no CFM prediction).",
                                   "Execute")
            source = self.rng.choice(["rigid", "cfm"])
            pose = self.rigid_pose if source == "rigid" else self.preview.pose
            model_version_id = self.preview.model_version_id if source == "cfm" else None
        else:
            source, pose = "manual", self.soft_pose
        assert pose is not None
        pair_id = None
        if (not blind and self.last_saved is not None and self.last_saved.proposal_id == proposal.id
                and np.allclose(self.last_saved.soft_pose7,
                                pose.aligned_to(self.rigid_pose), atol=1e-9)):
            pair_id = self.last_saved.pair_id
        with self._write_lock:
            result = self.robot.execute(self.frame, pose, gripper="finray")
            outcome = getattr(result, "outcome", "pending")
            suggested = outcome if outcome in ("success", "failure") else None
            measurements = dict(getattr(result, "measurements", {}) or {})
            try:
                trial = _services().create_trial(
                    self.ctx, self.capture.id, pose.to_list(), self.operator,
                    pose_source=source, pair_id=pair_id, model_version_id=model_version_id,
                    blind=blind, suggested_outcome=suggested, measurements=measurements,
                )
            except _refusals() as exc:
                raise StationError(str(exc), "Execute refused") from None
        waypoints = list(getattr(result, "waypoints", None) or []) or self.default_waypoints(pose)
        self.pending = PendingTrial(trial.id, source, blind, suggested,
                                    [(float(t), str(lbl), list(map(float, p)))
                                     for t, lbl, p in waypoints], measurements)
        self.stage = Stage.EXECUTED
        return self.pending

    def default_waypoints(self, pose: Pose) -> list[tuple[float, str, list[float]]]:
        """pre-grasp → grasp → lift → hold for a backend that reports none (camera frame)."""
        from collector.geometry import base_to_camera, camera_to_base

        t_bc = Pose.from_array7(self.capture.T_base_camera, "capture.T_base_camera")
        grasp_b = camera_to_base(pose, t_bc)
        lift_b = Pose(grasp_b.wxyz, grasp_b.xyz + np.array([0.0, 0.0, LIFT_HEIGHT]))
        lift_c = base_to_camera(lift_b, t_bc)
        return [
            (0.0, "pre-grasp", pose.pregrasp().to_list()),
            (1.0, "grasp", pose.to_list()),
            (2.0, "lift", lift_c.to_list()),
            (3.0, "hold", lift_c.to_list()),
        ]

    def label(self, outcome: str) -> tuple[Any, str]:
        """Write the operator's label; returns (trial, pose source revealed)."""
        self._require_login()
        if outcome not in ("success", "failure"):
            raise StationError(f"outcome must be success or failure, got {outcome!r}", "Label")
        if self.pending is None:
            raise StationError("Nothing to label: Execute first.", "Label")
        with self._write_lock:
            try:
                trial = _services().label_trial(self.ctx, self.pending.trial_id, outcome,
                                                self.operator)
            except _refusals() as exc:
                raise StationError(str(exc), "Label refused") from None
            source = self.pending.pose_source
            self.pending = None
            self.stage = Stage.SELECTED
            return trial, source

    # ------------------------------------------------------------------ counters
    def counters(self) -> dict[str, int]:
        """Live (not deleted) pairs: today (UTC), for this capture's object, by this operator."""
        from sqlalchemy import func
        from sqlmodel import select

        from db.engine import read_session
        from db.models import Capture, GraspPair

        self._require_login()
        today = datetime.now(UTC).replace(hour=0, minute=0, second=0, microsecond=0)
        live = GraspPair.deleted_at.is_(None)  # type: ignore[union-attr]
        with read_session(self.ctx.engine) as s:
            n_today = s.exec(select(func.count()).select_from(GraspPair)
                             .where(live, GraspPair.created_at >= today)).one()
            n_mine = s.exec(select(func.count()).select_from(GraspPair)
                            .where(live, GraspPair.operator_id == self.operator.id)).one()
            n_object = 0
            if self.capture is not None and self.capture.object_id is not None:
                n_object = s.exec(
                    select(func.count()).select_from(GraspPair)
                    .join(Capture, Capture.id == GraspPair.capture_id)
                    .where(live, Capture.object_id == self.capture.object_id)).one()
        return {"today": int(n_today), "object": int(n_object), "operator": int(n_mine)}


def elapsed_ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1000.0
