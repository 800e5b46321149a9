"""A pyrealsense2-shaped camera API over :mod:`collector.camera.sources`.

Use it exactly like ``import pyrealsense2 as rs``::

    from collector.camera import rs
    pipe = rs.pipeline()                       # default context: synthetic camera
    cfg = rs.config()
    cfg.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 30)
    cfg.enable_stream(rs.stream.color, 640, 480, rs.format.rgb8, 30)
    profile = pipe.start(cfg)
    scale = profile.get_device().first_depth_sensor().get_depth_scale()
    intr = profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics()
    frames = rs.align(rs.stream.depth).process(pipe.wait_for_frames())
    depth = np.asanyarray(frames.get_depth_frame().get_data())
    pipe.stop()

``cfg.enable_device_from_file(DIR)`` replays a replay folder (the real library takes a
.bag file there). To choose the synthetic scene, build the context with
:func:`collector.camera.backends.make_context`. Every public name here exists in the
real ``pyrealsense2`` with a compatible call shape (checked by
``tests/integration/test_realsense_conformance.py``); nothing extra is public.

Frames come from one :class:`~collector.camera.frame.CapturedFrame`, whose colour is
already registered to depth, so ``align`` to depth is the identity, and align to colour
too (same intrinsics). ``frame.get_data()`` returns a read-only numpy array (the real
one returns a buffer; ``np.asanyarray`` works on both).
"""

from __future__ import annotations

import time
from enum import IntEnum
from typing import Any

import numpy as np

from collector.camera.frame import CapturedFrame
from collector.camera.intrinsics import MODELS
from collector.camera.sources import CameraError, FrameSource, ReplaySource, SyntheticSource


class stream(IntEnum):  # noqa: N801 - pyrealsense2 names
    any = 0
    depth = 1
    color = 2
    infrared = 3


class format(IntEnum):  # noqa: N801,A001
    any = 0
    z16 = 1
    rgb8 = 5
    bgr8 = 6
    rgba8 = 7
    bgra8 = 8
    y8 = 9
    y16 = 10


class distortion(IntEnum):  # noqa: N801
    none = 0
    modified_brown_conrady = 1
    inverse_brown_conrady = 2
    ftheta = 3
    brown_conrady = 4
    kannala_brandt4 = 5


class camera_info(IntEnum):  # noqa: N801
    name = 0
    serial_number = 1
    firmware_version = 2
    product_id = 7
    product_line = 10


class intrinsics:  # noqa: N801
    """Like ``rs.intrinsics``: plain read-write attributes."""

    def __init__(self) -> None:
        self.width = 0
        self.height = 0
        self.ppx = 0.0
        self.ppy = 0.0
        self.fx = 0.0
        self.fy = 0.0
        self.model = distortion.none
        self.coeffs = [0.0, 0.0, 0.0, 0.0, 0.0]

    def __repr__(self) -> str:
        return (f"[ {self.width}x{self.height}  p[{self.ppx} {self.ppy}]  f[{self.fx} {self.fy}]"
                f"  {self.model.name} {self.coeffs} ]")


def _make(cls: type, **state: Any) -> Any:
    """Build an internal object (frames, profiles, devices) without a public constructor."""
    obj = cls.__new__(cls)
    obj.__dict__.update(state)
    return obj


class _Internal:
    """Objects the pipeline hands out; like librealsense's, they are not built by users."""

    def __init__(self, *args: Any) -> None:
        raise TypeError(f"{type(self).__name__} objects come from a pipeline, not a constructor")


def _rs_intrinsics(src: FrameSource) -> intrinsics:
    i = intrinsics()
    s = src.intrinsics
    i.width, i.height, i.ppx, i.ppy, i.fx, i.fy = s.width, s.height, s.ppx, s.ppy, s.fx, s.fy
    i.model = distortion(MODELS.index(s.model))
    i.coeffs = list(s.coeffs)
    return i


# --------------------------------------------------------------------------- profiles


class stream_profile(_Internal):  # noqa: N801
    _kind: stream
    _fmt: format
    _fps: int
    _src: FrameSource

    def stream_type(self) -> stream:
        return self._kind

    def format(self) -> format:
        return self._fmt

    def fps(self) -> int:
        return self._fps

    def stream_index(self) -> int:
        return 0

    def stream_name(self) -> str:
        return "Depth" if self._kind == stream.depth else "Color"

    def is_video_stream_profile(self) -> bool:
        return True

    def as_video_stream_profile(self) -> video_stream_profile:
        return _make(video_stream_profile, **self.__dict__)


class video_stream_profile(stream_profile):  # noqa: N801
    def width(self) -> int:
        return self._src.intrinsics.width

    def height(self) -> int:
        return self._src.intrinsics.height

    def get_intrinsics(self) -> intrinsics:
        return _rs_intrinsics(self._src)

    @property
    def intrinsics(self) -> intrinsics:
        return self.get_intrinsics()


class sensor(_Internal):  # noqa: N801
    _src: FrameSource

    def is_depth_sensor(self) -> bool:
        return True

    def as_depth_sensor(self) -> depth_sensor:
        return _make(depth_sensor, _src=self._src)


class depth_sensor(sensor):  # noqa: N801
    def get_depth_scale(self) -> float:
        return float(self._src.depth_scale)


class device(_Internal):  # noqa: N801
    _src: FrameSource

    def first_depth_sensor(self) -> depth_sensor:
        return _make(depth_sensor, _src=self._src)

    def query_sensors(self) -> list[sensor]:
        return [_make(depth_sensor, _src=self._src)]

    @property
    def sensors(self) -> list[sensor]:
        return self.query_sensors()

    def supports(self, info: camera_info) -> bool:
        return camera_info(info) in (camera_info.name, camera_info.serial_number,
                                     camera_info.product_line)

    def get_info(self, info: camera_info) -> str:
        info = camera_info(info)
        if info == camera_info.name:
            return f"softgrasp {self._src.name} camera (D415-like)"
        if info == camera_info.serial_number:
            return f"{self._src.name}-0"
        if info == camera_info.product_line:
            return "D400"
        raise RuntimeError(f"info {info.name} not supported by the {self._src.name} camera")

    def is_connected(self) -> bool:
        return True


class pipeline_profile(_Internal):  # noqa: N801
    _src: FrameSource
    _streams: list[stream_profile]

    def get_device(self) -> device:
        return _make(device, _src=self._src)

    def get_streams(self) -> list[stream_profile]:
        return list(self._streams)

    def get_stream(self, stream_type: stream, stream_index: int = -1) -> stream_profile:
        for s in self._streams:
            if s.stream_type() == stream_type:
                return s
        raise RuntimeError(f"stream {stream(stream_type).name} is not enabled in this profile")


# --------------------------------------------------------------------------- frames


def _frame(cls: type, data: np.ndarray, profile: stream_profile, number: int, ts: float,
           captured: CapturedFrame, **more: Any) -> Any:
    data = data.view()
    data.setflags(write=False)
    return _make(cls, _data=data, _profile=profile, _number=number, _ts=ts, _captured=captured,
                 **more)


class frame(_Internal):  # noqa: N801
    _data: np.ndarray
    _profile: stream_profile
    _number: int
    _ts: float
    _captured: CapturedFrame

    def __bool__(self) -> bool:
        return True

    def get_data(self) -> np.ndarray:
        return self._data

    @property
    def data(self) -> np.ndarray:
        return self._data

    def get_data_size(self) -> int:
        return int(self._data.nbytes)

    def get_frame_number(self) -> int:
        return self._number

    @property
    def frame_number(self) -> int:
        return self._number

    def get_timestamp(self) -> float:
        return self._ts

    @property
    def timestamp(self) -> float:
        return self._ts

    def get_profile(self) -> stream_profile:
        return self._profile

    @property
    def profile(self) -> stream_profile:
        return self._profile

    def is_video_frame(self) -> bool:
        return self._data.ndim >= 2

    def is_depth_frame(self) -> bool:
        return self._profile.stream_type() == stream.depth

    def is_frameset(self) -> bool:
        return False

    def as_video_frame(self) -> video_frame:
        return _make(video_frame, **{k: v for k, v in self.__dict__.items() if k != "_frames"})

    def as_depth_frame(self) -> depth_frame:
        if not self.is_depth_frame():
            raise RuntimeError("not a depth frame")
        return _make(depth_frame, **{k: v for k, v in self.__dict__.items() if k != "_frames"})


class video_frame(frame):  # noqa: N801
    def get_width(self) -> int:
        return int(self._data.shape[1])

    def get_height(self) -> int:
        return int(self._data.shape[0])

    @property
    def width(self) -> int:
        return self.get_width()

    @property
    def height(self) -> int:
        return self.get_height()

    def get_bytes_per_pixel(self) -> int:
        return int(self._data.itemsize * (self._data.shape[2] if self._data.ndim == 3 else 1))

    def get_stride_in_bytes(self) -> int:
        return int(self._data.strides[0])


class depth_frame(video_frame):  # noqa: N801
    def get_units(self) -> float:
        return float(self._captured.depth_scale)

    def get_distance(self, x: int, y: int) -> float:
        """Metres at column ``x``, row ``y`` (0.0 where invalid)."""
        h, w = self._data.shape
        if not (0 <= x < w and 0 <= y < h):
            raise RuntimeError(f"pixel ({x}, {y}) outside the {w}x{h} image")
        return float(self._data[int(y), int(x)]) * self.get_units()


class composite_frame(frame):  # noqa: N801
    _frames: list[frame]

    def is_frameset(self) -> bool:
        return True

    def size(self) -> int:
        return len(self._frames)

    def __len__(self) -> int:
        return len(self._frames)

    def __getitem__(self, index: int) -> frame:
        return self._frames[index]

    def __iter__(self):
        return iter(self._frames)

    def first(self, s: stream, f: format = format.any) -> frame:
        for fr in self._frames:
            if fr._profile.stream_type() == s and (f == format.any or fr._profile.format() == f):
                return fr
        raise RuntimeError(f"frameset has no {stream(s).name} frame")

    def get_depth_frame(self) -> depth_frame:
        return self.first(stream.depth).as_depth_frame()

    def get_color_frame(self, index: int = 0) -> video_frame:
        return self.first(stream.color).as_video_frame()


class align:  # noqa: N801
    """Depth and colour of every backend are already registered: ``process`` is a no-op."""

    def __init__(self, align_to: stream) -> None:
        self._to = stream(align_to)

    def process(self, frames: composite_frame) -> composite_frame:
        return frames


# --------------------------------------------------------------------------- config / pipeline


class config:  # noqa: N801
    def __init__(self) -> None:
        self._streams: dict[stream, tuple[format, int]] = {}
        self._file: tuple[str, bool] | None = None
        self._wh: tuple[int, int] | None = None

    def enable_stream(self, stream_type: stream, *args: Any, **kwargs: Any) -> None:
        """The real overloads: (s), (s, index), (s, format, fps), (s, w, h, format, fps),
        (s, index, format, fps), (s, index, w, h, format, fps); keywords ``stream_index``,
        ``width``, ``height``, ``format``, ``framerate``. Width/height must be 0 or the
        camera's (checked at ``pipeline.start``)."""
        s = stream(stream_type)
        if s not in (stream.depth, stream.color):
            raise RuntimeError(f"stream {s.name} is not provided by this camera")
        pos = list(args)
        fmt_at = next((i for i, a in enumerate(pos) if isinstance(a, format)), None)
        if fmt_at is None:
            ints, fmt, fps = pos, kwargs.get("format"), kwargs.get("framerate", 30)
            if len(ints) > 1:
                raise TypeError("enable_stream(): width/height need a format and framerate")
        else:
            ints, fmt = pos[:fmt_at], pos[fmt_at]
            fps = pos[fmt_at + 1] if len(pos) > fmt_at + 1 else kwargs.get("framerate", 30)
        if len(ints) > 3:
            raise TypeError(f"enable_stream(): too many arguments {args!r}")
        wh = tuple(int(v) for v in ints[-2:]) if len(ints) >= 2 else None
        if "width" in kwargs or "height" in kwargs:
            wh = (int(kwargs.get("width", 0)), int(kwargs.get("height", 0)))
        fmt = format(fmt) if fmt is not None else (format.z16 if s == stream.depth else format.rgb8)
        allowed = (format.z16,) if s == stream.depth else (format.rgb8, format.bgr8)
        if fmt == format.any:
            fmt = allowed[0]
        if fmt not in allowed:
            raise RuntimeError(f"{s.name} supports formats {[a.name for a in allowed]}")
        self._streams[s] = (fmt, int(fps))
        if wh is not None:
            self._wh = wh

    def disable_all_streams(self) -> None:
        self._streams.clear()

    def disable_stream(self, stream: stream, index: int = -1) -> None:  # noqa: A002
        self._streams.pop(globals()["stream"](stream), None)

    def enable_all_streams(self) -> None:
        self._streams = {stream.depth: (format.z16, 30), stream.color: (format.rgb8, 30)}

    def enable_device_from_file(self, file_name: str, repeat_playback: bool = True) -> None:
        self._file = (str(file_name), bool(repeat_playback))


class device_list(_Internal):  # noqa: N801
    _devices: list[device]

    def __len__(self) -> int:
        return len(self._devices)

    def size(self) -> int:
        return len(self._devices)

    def __getitem__(self, index: int) -> device:
        return self._devices[index]

    def front(self) -> device:
        return self._devices[0]


class context:  # noqa: N801
    """Holds the frame source; the default is a synthetic camera (one tomato-soup can)."""

    def __init__(self) -> None:
        self._source: FrameSource | None = None

    def _get_source(self) -> FrameSource:
        if self._source is None:
            self._source = SyntheticSource()
        return self._source

    def query_devices(self) -> device_list:
        return _make(device_list, _devices=[_make(device, _src=self._get_source())])

    @property
    def devices(self) -> device_list:
        return self.query_devices()


class pipeline:  # noqa: N801
    def __init__(self, ctx: context | None = None) -> None:
        self._ctx = ctx if ctx is not None else context()
        self._src: FrameSource | None = None
        self._profile: pipeline_profile | None = None
        self._number = 0

    def start(self, config: config | None = None) -> pipeline_profile:  # noqa: A002
        if self._profile is not None:
            raise RuntimeError("pipeline already started")
        cfg = config if config is not None else globals()["config"]()
        if cfg._file is not None:
            try:
                src: FrameSource = ReplaySource(cfg._file[0], repeat=cfg._file[1])
            except ValueError as exc:
                raise RuntimeError(str(exc)) from exc
        else:
            src = self._ctx._get_source()
        wh = cfg._wh
        if wh and wh != (0, 0) and wh != (src.intrinsics.width, src.intrinsics.height):
            raise RuntimeError(f"Couldn't resolve requests: {wh[0]}x{wh[1]} not offered (camera "
                               f"is {src.intrinsics.width}x{src.intrinsics.height})")
        streams = cfg._streams or {stream.depth: (format.z16, 30), stream.color: (format.rgb8, 30)}
        profiles = [_make(stream_profile, _kind=s, _fmt=f, _fps=fps, _src=src)
                    for s, (f, fps) in streams.items()]
        self._src = src
        self._profile = _make(pipeline_profile, _src=src, _streams=profiles)
        return self._profile

    def stop(self) -> None:
        if self._profile is None:
            raise RuntimeError("stop() cannot be called before start()")
        self._profile = None
        self._src = None

    def get_active_profile(self) -> pipeline_profile:
        if self._profile is None:
            raise RuntimeError("get_active_profile() cannot be called before start()")
        return self._profile

    def wait_for_frames(self, timeout_ms: int = 5000) -> composite_frame:
        if self._profile is None or self._src is None:
            raise RuntimeError("wait_for_frames cannot be called before start()")
        try:
            cap = self._src.next_frame()
        except CameraError as exc:
            raise RuntimeError(str(exc)) from exc
        self._number += 1
        ts = time.time() * 1000.0
        frames: list[frame] = []
        for prof in self._profile.get_streams():
            if prof.stream_type() == stream.depth:
                frames.append(_frame(depth_frame, cap.depth, prof, self._number, ts, cap))
            elif cap.color is not None:
                data = cap.color if prof.format() == format.rgb8 else cap.color[..., ::-1].copy()
                frames.append(_frame(video_frame, data, prof, self._number, ts, cap))
        return _frame(composite_frame, cap.depth, frames[0]._profile, self._number, ts, cap,
                      _frames=frames)

    def poll_for_frames(self) -> composite_frame:
        return self.wait_for_frames()

    def try_wait_for_frames(self, timeout_ms: int = 5000) -> tuple[bool, composite_frame]:
        try:
            return True, self.wait_for_frames(timeout_ms)
        except RuntimeError:
            return False, None  # type: ignore[return-value]


def rs2_deproject_pixel_to_point(intrin: intrinsics, pixel: list[float], depth: float) -> list[float]:
    """Pinhole deprojection (no-distortion path of librealsense)."""
    x = (pixel[0] - intrin.ppx) / intrin.fx
    y = (pixel[1] - intrin.ppy) / intrin.fy
    return [depth * x, depth * y, depth]


def rs2_project_point_to_pixel(intrin: intrinsics, point: list[float]) -> list[float]:
    """Pinhole projection (no-distortion path of librealsense)."""
    x, y = point[0] / point[2], point[1] / point[2]
    return [x * intrin.fx + intrin.ppx, y * intrin.fy + intrin.ppy]


__all__ = [
    "align", "camera_info", "composite_frame", "config", "context", "depth_frame",
    "depth_sensor", "device", "device_list", "distortion", "format", "frame", "intrinsics",
    "pipeline", "pipeline_profile", "rs2_deproject_pixel_to_point", "rs2_project_point_to_pixel",
    "sensor", "stream", "stream_profile", "video_frame", "video_stream_profile",
]
