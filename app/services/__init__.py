"""Business operations shared by the REST API, the operator station, the automatic
operator and the demo. Every function validates its input (errors name the field, see
:mod:`app.services.errors`) and writes nothing on error; writes are attributed to an
:class:`db.models.Operator`. Returned rows are committed and detached (attributes loaded).
"""

from app.services.captures import (
    capture_cloud,
    create_capture,
    get_capture,
    load_frame,
    load_images,
    upload_capture,
)
from app.services.errors import (
    Conflict,
    Forbidden,
    InvalidInput,
    NotFound,
    ServiceError,
    TooLarge,
)
from app.services.objects import ensure_object, sync_objects
from app.services.pairs import delete_pair, get_pair, list_pairs, save_pair, undo_delete
from app.services.proposals import list_proposals, run_proposals, store_proposals
from app.services.trials import create_trial, get_trial, label_trial, list_trials

__all__ = [
    "Conflict", "Forbidden", "InvalidInput", "NotFound", "ServiceError", "TooLarge",
    "capture_cloud", "create_capture", "create_trial", "delete_pair", "ensure_object",
    "get_capture", "get_pair", "get_trial", "label_trial", "list_pairs", "list_proposals",
    "list_trials", "load_frame", "load_images", "run_proposals", "save_pair", "store_proposals",
    "sync_objects", "undo_delete", "upload_capture",
]
