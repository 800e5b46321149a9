"""Settings from ``SOFTGRASP_*`` environment variables and an optional ``.env`` file.

Every field below is read from ``SOFTGRASP_<FIELD>`` (case-insensitive); the database URL
also from plain ``DATABASE_URL``. Defaults are embedded and offline: SQLite under
``./data``, the synthetic camera, the built-in proposer, the simulated robot.
Invalid values stop start-up with a message naming the variable (:func:`load_settings`).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import AliasChoices, Field, ValidationError, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

ENV_PREFIX = "SOFTGRASP_"


class SettingsError(RuntimeError):
    """Raised when configuration is invalid; the message names each bad variable."""


class Settings(BaseSettings):
    """All runtime configuration. See README "Settings" for the full table."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX,
        env_file=".env",
        env_file_encoding="utf-8",
        extra="ignore",
        populate_by_name=True,
    )

    data_dir: Path = Field(Path("./data"), description="Database, blobs, artifacts.")
    database_url: str | None = Field(
        None,
        validation_alias=AliasChoices("SOFTGRASP_DATABASE_URL", "DATABASE_URL"),
        description="SQLAlchemy URL; default sqlite:///<data_dir>/softgrasp.db",
    )
    host: str = Field("127.0.0.1", description="Bind address of both servers.")
    web_port: int = Field(8000, ge=0, le=65535, description="FastAPI dashboard + REST API.")
    operator_port: int = Field(8080, ge=0, le=65535, description="viser operator station.")
    camera: Literal["synthetic", "replay", "realsense"] = "synthetic"
    replay_dir: Path | None = Field(None, description="Folder for the replay camera.")
    camera_pose: list[float] | None = Field(
        None,
        description="Hand–eye calibrated T_base_camera of a real camera, 7 numbers "
        "[qw,qx,qy,qz,tx,ty,tz] as JSON; default 0.45 m straight above the base origin.",
    )
    proposer: Literal["builtin", "anygrasp"] = "builtin"
    anygrasp_checkpoint: Path | None = Field(None, description="AnyGrasp SDK checkpoint.")
    robot: Literal["sim", "record", "franka"] = "sim"
    robot_ip: str | None = Field(None, description="Franka controller address.")
    max_upload_mb: float = Field(20.0, gt=0, le=1024, description="Largest accepted upload.")
    worker: bool = Field(True, description="serve starts and supervises a training worker.")
    worker_torch_threads: int | None = Field(
        None, ge=1, le=256, description="torch threads for training (default: cores − 1)."
    )
    worker_poll_s: float = Field(1.0, gt=0, le=60, description="Worker queue poll interval.")
    worker_parallel_jobs: bool = Field(
        False, description="Let a worker's retrain run while another retrain runs."
    )
    auto_activate: bool = Field(True, description="Activate a model that beats the active one.")
    cors_origins: list[str] = Field(default_factory=list, description="Allowed CORS origins.")
    log_level: Literal["debug", "info", "warning", "error"] = "info"
    torch_threads: int = Field(1, ge=1, le=256, description="torch threads for previews.")

    @field_validator("database_url")
    @classmethod
    def _check_url(cls, v: str | None) -> str | None:
        if v is not None and "://" not in v:
            raise ValueError("must be an SQLAlchemy URL such as sqlite:///path or postgresql://...")
        return v

    @field_validator("camera_pose")
    @classmethod
    def _check_camera_pose(cls, v: list[float] | None) -> list[float] | None:
        if v is None:
            return v
        from collector.geometry import PoseError, validate_pose7

        try:
            return [float(x) for x in validate_pose7(v, "camera_pose")]
        except PoseError as exc:
            raise ValueError(exc.reason) from None

    @property
    def db_url(self) -> str:
        """The effective database URL."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'softgrasp.db').resolve()}"

    @property
    def blob_dir(self) -> Path:
        return self.data_dir / "blobs"

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * 1024 * 1024)

    def ensure_dirs(self) -> None:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.blob_dir.mkdir(parents=True, exist_ok=True)


def _env_name(loc: tuple) -> str:
    field = str(loc[0]) if loc else "?"
    if field in ("database_url", "SOFTGRASP_DATABASE_URL", "DATABASE_URL"):
        return "SOFTGRASP_DATABASE_URL (or DATABASE_URL)"
    return ENV_PREFIX + field.upper()


def load_settings(**overrides: object) -> Settings:
    """Build :class:`Settings`, turning validation errors into one readable :class:`SettingsError`."""
    try:
        return Settings(**overrides)  # type: ignore[arg-type]
    except ValidationError as exc:
        lines = [
            f"  {_env_name(err['loc'])}: {err['msg']} (got {err.get('input')!r})"
            for err in exc.errors()
        ]
        raise SettingsError("invalid configuration:\n" + "\n".join(lines)) from None


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Process-wide settings (cached). Tests build their own with :func:`load_settings`."""
    return load_settings()
