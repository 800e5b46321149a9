"""Replay folders: captures on disk, read and written with OpenCV.

Folder format (one camera, any number of frames)::

    DIR/
      intrinsics.json        {"width", "height", "fx", "fy", "ppx", "ppy",
                              "model", "coeffs": [5], "depth_scale": 0.001}
      frames.json            optional index: {"format": "softgrasp-replay", "version": 1,
                              "frames": [{"index", "depth", "color", "labels",
                              "T_base_camera": [7], "scene_spec": {...} | null,
                              "source": "synthetic" | ...}]}
      000000_depth.png       16-bit single-channel PNG, value × depth_scale = metres, 0 = invalid
      000000_color.png       8-bit 3-channel PNG (BGR on disk as OpenCV writes; RGB in memory)
      000000_labels.png      optional 8-bit instance mask of synthetic frames
      ...

Without ``frames.json`` the frames are the sorted ``*_depth.png`` files, each with an
optional ``<stem>_color.png``, and ``T_base_camera`` is :data:`DEFAULT_T_BASE_CAMERA`
(0.45 m straight above the origin) — so a folder of images saved by another tool replays.
Depth is read with ``cv2.IMREAD_UNCHANGED`` and must be uint16; PNG is lossless, so a
folder written by :func:`write_replay` reads back bit-identical.

:func:`write_replay` validates every frame first, writes into a temporary sibling folder
and renames it into place: on error nothing is left at the destination.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from collector.camera.frame import CapturedFrame, FrameError, validate_images
from collector.camera.intrinsics import Intrinsics, IntrinsicsError
from collector.geometry import Pose, PoseError, look_at
from collector.scenespec import SceneSpec

FORMAT = "softgrasp-replay"
VERSION = 1
DEFAULT_T_BASE_CAMERA = look_at((0.0, 0.0, 0.45), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))


class ReplayError(ValueError):
    """A bad replay folder; the message names the file (and field)."""

    def __init__(self, message: str, file: str | os.PathLike[str], field: str | None = None):
        where = f"{file}" + (f" [{field}]" if field else "")
        super().__init__(f"{where}: {message}")
        self.file = str(file)
        self.field = field


def _cv2():
    import cv2

    return cv2


# --------------------------------------------------------------------------- reading


def read_intrinsics(folder: str | os.PathLike[str]) -> tuple[Intrinsics, float]:
    """(intrinsics, depth_scale) from ``folder/intrinsics.json``."""
    path = Path(folder) / "intrinsics.json"
    if not path.is_file():
        raise ReplayError("missing (every replay folder needs intrinsics.json)", path)
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReplayError(f"not valid JSON ({exc})", path) from None
    try:
        intr = Intrinsics.from_dict(d)
    except IntrinsicsError as exc:
        raise ReplayError(str(exc).split(": ", 1)[-1], path, exc.field) from None
    scale = d.get("depth_scale", 0.001)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0 < scale < 1:
        raise ReplayError(f"must be a number in (0, 1) metres per unit, got {scale!r}", path,
                          "depth_scale")
    return intr, float(scale)


def _read_depth(path: Path, intr: Intrinsics) -> np.ndarray:
    cv2 = _cv2()
    if not path.is_file():
        raise ReplayError("missing depth image", path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ReplayError("not a readable image", path)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise ReplayError(
            f"depth must be a 16-bit single-channel image, got {img.dtype} with shape {img.shape}",
            path)
    try:
        validate_images(img, None, intr)
    except FrameError as exc:
        raise ReplayError(str(exc).split(": ", 1)[-1], path) from None
    return img


def _read_color(path: Path, depth_shape: tuple[int, int]) -> np.ndarray:
    cv2 = _cv2()
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ReplayError("not a readable image", path)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ReplayError(f"colour must be an 8-bit 3-channel image, got {img.dtype} "
                          f"with shape {img.shape}", path)
    if img.shape[:2] != depth_shape:
        raise ReplayError(f"size {img.shape[1]}×{img.shape[0]} does not match the depth image "
                          f"{depth_shape[1]}×{depth_shape[0]}", path)
    return np.ascontiguousarray(img[..., ::-1])


def _read_labels(path: Path, depth_shape: tuple[int, int]) -> np.ndarray:
    cv2 = _cv2()
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint8 or img.shape != depth_shape:
        raise ReplayError("labels must be an 8-bit single-channel image of the depth size", path)
    return img


class ReplayFolder:
    """A replay folder opened for reading; frames load lazily (:meth:`frame`)."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ReplayError("not a folder", self.folder)
        self.intrinsics, self.depth_scale = read_intrinsics(self.folder)
        self.entries = self._index()
        if not self.entries:
            raise ReplayError("no frames (*_depth.png) found", self.folder)

    def _index(self) -> list[dict[str, Any]]:
        index = self.folder / "frames.json"
        if index.is_file():
            try:
                d = json.loads(index.read_text())
                frames = d["frames"]
                if not isinstance(frames, list):
                    raise TypeError("frames must be a list")
                for e in frames:
                    if not isinstance(e, dict) or not isinstance(e.get("depth"), str):
                        raise TypeError("each frame needs a 'depth' file name")
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise ReplayError(f"malformed index ({exc})", index, "frames") from None
            return frames
        out = []
        for p in sorted(self.folder.glob("*_depth.png")):
            stem = p.name[: -len("_depth.png")]
            color = f"{stem}_color.png"
            out.append({"depth": p.name,
                        "color": color if (self.folder / color).is_file() else None})
        return out

    def __len__(self) -> int:
        return len(self.entries)

    def frame(self, i: int) -> CapturedFrame:
        e = self.entries[i % len(self.entries)]
        depth = _read_depth(self.folder / e["depth"], self.intrinsics)
        color = _read_color(self.folder / e["color"], depth.shape) if e.get("color") else None
        labels = _read_labels(self.folder / e["labels"], depth.shape) if e.get("labels") else None
        index = self.folder / "frames.json"
        try:
            T = (Pose.from_array7(e["T_base_camera"], "T_base_camera")
                 if e.get("T_base_camera") is not None else DEFAULT_T_BASE_CAMERA)
            spec = SceneSpec.from_dict(e["scene_spec"]) if e.get("scene_spec") else None
        except (PoseError, KeyError, TypeError, ValueError) as exc:
            raise ReplayError(f"frame {i}: {exc}", index, "frames") from None
        meta = {"replay_dir": str(self.folder), "replay_index": i % len(self.entries)}
        if e.get("object"):
            meta["object"] = e["object"]
        if e.get("source"):
            meta["recorded_source"] = e["source"]
        return CapturedFrame(depth=depth, color=color, intrinsics=self.intrinsics,
                             depth_scale=self.depth_scale, T_base_camera=T, scene_spec=spec,
                             source="replay", labels=labels, meta=meta)

    def frames(self) -> list[CapturedFrame]:
        return [self.frame(i) for i in range(len(self))]


def read_replay(folder: str | os.PathLike[str]) -> list[CapturedFrame]:
    """All frames of a replay folder (validated; errors name the file)."""
    return ReplayFolder(folder).frames()


# --------------------------------------------------------------------------- writing


def write_replay(
    folder: str | os.PathLike[str],
    frames: Iterable[CapturedFrame],
    *,
    overwrite: bool = False,
    objects: Iterable[str | None] | None = None,
) -> Path:
    """Write ``frames`` (same intrinsics and depth scale) as a new replay folder, atomically.

    ``folder`` must not exist (or be an empty folder); with ``overwrite`` an existing
    replay folder is replaced. ``objects`` optionally records the object name per frame.
    """
    cv2 = _cv2()
    dest = Path(folder)
    frames = list(frames)
    names = list(objects) if objects is not None else [None] * len(frames)
    if not frames:
        raise ReplayError("no frames to write", dest)
    if len(names) != len(frames):
        raise ReplayError("objects must name one object per frame", dest, "objects")
    intr, scale = frames[0].intrinsics, frames[0].depth_scale
    for i, f in enumerate(frames):
        if f.intrinsics != intr or f.depth_scale != scale:
            raise ReplayError(f"frame {i} has other intrinsics/depth scale than frame 0", dest)
        validate_images(f.depth, f.color, f.intrinsics, f.labels, where=f"frame {i}")
    if dest.exists():
        if not dest.is_dir():
            raise ReplayError("exists and is not a folder", dest)
        if any(dest.iterdir()) and not overwrite:
            raise ReplayError("exists and is not empty (choose a new folder)", dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.tmp-", dir=dest.parent))
    try:
        os.chmod(tmp, 0o755)  # mkdtemp makes 0700; a replay folder is ordinary data
        entries = []
        for i, f in enumerate(frames):
            e: dict[str, Any] = {"index": i, "depth": f"{i:06d}_depth.png", "color": None,
                                 "labels": None, "T_base_camera": f.T_base_camera.to_list(),
                                 "scene_spec": f.scene_spec.to_dict() if f.scene_spec else None,
                                 "source": f.source, "object": names[i]}
            _imwrite(cv2, tmp / e["depth"], f.depth)
            if f.color is not None:
                e["color"] = f"{i:06d}_color.png"
                _imwrite(cv2, tmp / e["color"], np.ascontiguousarray(f.color[..., ::-1]))
            if f.labels is not None:
                e["labels"] = f"{i:06d}_labels.png"
                _imwrite(cv2, tmp / e["labels"], f.labels)
            entries.append(e)
        intr_d = intr.to_dict() | {"depth_scale": scale}
        (tmp / "intrinsics.json").write_text(json.dumps(intr_d, indent=2) + "\n")
        (tmp / "frames.json").write_text(
            json.dumps({"format": FORMAT, "version": VERSION, "frames": entries}, indent=1) + "\n")
        _fsync_dir_files(tmp)
        if dest.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.old-", dir=dest.parent))
            os.replace(dest, old / "x")
            os.replace(tmp, dest)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def _imwrite(cv2, path: Path, img: np.ndarray) -> None:
    if not cv2.imwrite(str(path), img):
        raise ReplayError("OpenCV could not write the image", path)


def _fsync_dir_files(folder: Path) -> None:
    for p in folder.iterdir():
        with open(p, "rb") as fh:
            os.fsync(fh.fileno())
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
