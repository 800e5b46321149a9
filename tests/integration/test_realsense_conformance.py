"""The stub (collector.camera.rs) offers nothing the real pyrealsense2 lacks.

For every public name of the stub: the real module has it; classes and enums exist with
every public member; a method is a method in both and a property a property; each stub
method's parameters match one overload of the real method, read from pybind11's
``__doc__`` signatures (``name(self: T, a: A, b: B = d) -> R``), by name and by which
parameters are required; enum members have the real integer values.
"""

from __future__ import annotations

import enum
import inspect
import re

import pytest

from collector.camera import rs as stub

real = pytest.importorskip("pyrealsense2", reason="the test extra installs pyrealsense2")

SIG = re.compile(r"^(?:\d+\. )?(\w+)\((.*)\) -> .*$")


def _overloads(func, name: str) -> list[list[tuple[str, bool]]]:
    """[(param, has_default), ...] per overload of a pybind11 function, without self."""
    out = []
    for line in (func.__doc__ or "").splitlines():
        m = SIG.match(line.strip())
        if not m or m.group(1) != name:
            continue
        params = []
        depth = 0
        cur = ""
        for ch in m.group(2) + ",":
            if ch in "[(<":
                depth += 1
            elif ch in "])>":
                depth -= 1
            if ch == "," and depth == 0:
                if cur.strip():
                    params.append(cur.strip())
                cur = ""
            else:
                cur += ch
        parsed = []
        for p in params:
            pname = p.split(":")[0].split("=")[0].strip()
            if pname in ("self", "*args", "**kwargs"):
                continue
            parsed.append((pname, "=" in p))
        out.append(parsed)
    return out


def _stub_params(func) -> tuple[list[tuple[str, bool]], bool]:
    sig = inspect.signature(func)
    params = []
    var = False
    for p in list(sig.parameters.values()):
        if p.name == "self":
            continue
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            var = True
            continue
        params.append((p.name, p.default is not p.empty))
    return params, var


def _public(obj) -> list[str]:
    return [n for n in vars(obj) if not n.startswith("_")]


STUB_NAMES = sorted(stub.__all__)


def test_stub_exports_only_real_names():
    for name in STUB_NAMES:
        assert hasattr(real, name), f"pyrealsense2 has no {name}"
    extra = [n for n in dir(stub) if not n.startswith("_") and n not in STUB_NAMES
             and getattr(getattr(stub, n), "__module__", "") == stub.__name__]
    assert extra == [], f"public stub names missing from __all__: {extra}"


@pytest.mark.parametrize("name", [n for n in STUB_NAMES if isinstance(getattr(stub, n), type)])
def test_class_members_exist_with_the_same_kind_and_call_shape(name):
    s_cls, r_cls = getattr(stub, name), getattr(real, name)
    if issubclass(s_cls, enum.Enum):
        for member in s_cls:
            assert hasattr(r_cls, member.name), f"{name}.{member.name} not in pyrealsense2"
            assert int(getattr(r_cls, member.name)) == int(member.value), f"{name}.{member.name}"
        return
    members = set()
    for klass in s_cls.__mro__:
        if klass.__module__ == stub.__name__:
            members |= set(_public(klass))
    for attr in sorted(members):
        assert hasattr(r_cls, attr), f"pyrealsense2.{name} has no {attr}"
        s_attr = inspect.getattr_static(s_cls, attr)
        r_attr = inspect.getattr_static(r_cls, attr)
        if isinstance(s_attr, property):
            assert isinstance(r_attr, property), f"{name}.{attr}: property in stub only"
            continue
        assert not isinstance(r_attr, property), f"{name}.{attr} is a property in pyrealsense2"
        _check_call_shape(f"{name}.{attr}", getattr(s_cls, attr), getattr(r_cls, attr), attr)
    # __init__ shape (internal classes refuse construction: *args raising TypeError)
    _check_call_shape(f"{name}.__init__", s_cls.__init__, r_cls.__init__, "__init__")
    if _stub_params(s_cls.__init__)[1]:
        with pytest.raises(TypeError):
            s_cls()
    # instance attributes of plain-data classes (intrinsics) are real properties
    if name == "intrinsics":
        for attr in vars(s_cls()):
            assert isinstance(inspect.getattr_static(r_cls, attr), property), attr


def _check_call_shape(label, s_func, r_func, name):
    """Every way of calling the stub (each count of its optional parameters) is a way of
    calling some real overload: same parameter names in order, the rest defaulted."""
    overloads = _overloads(r_func, name)
    if not overloads:  # a pybind11 function without a parsable signature
        pytest.fail(f"{label}: no signature in pyrealsense2 docs")
    params, var = _stub_params(s_func)
    if var:
        # *args dispatch (enable_stream) or a constructor that refuses users (_Internal):
        # named parameters must be names the real overloads use
        assert {p for p, _ in params} <= {p for ov in overloads for p, _ in ov}, label
        return
    n_req = sum(1 for _, d in params if not d)
    for k in range(n_req, len(params) + 1):
        names = [p for p, _ in params[:k]]
        ok = any([p for p, _ in ov[:k]] == names and all(d for _, d in ov[k:])
                 for ov in overloads if len(ov) >= k)
        assert ok, f"{label}({', '.join(names)}) matches no pyrealsense2 overload {overloads}"


@pytest.mark.parametrize("name", [n for n in STUB_NAMES if inspect.isfunction(getattr(stub, n))])
def test_module_functions_match(name):
    _check_call_shape(name, getattr(stub, name), getattr(real, name), name)


def test_same_code_runs_on_the_real_module_up_to_the_missing_device():
    """The sample flow on the real library fails only where a device is needed."""
    cfg = real.config()
    cfg.enable_stream(real.stream.depth, 640, 480, real.format.z16, 30)
    cfg.enable_stream(real.stream.color, 640, 480, real.format.rgb8, 30)
    align = real.align(real.stream.color)
    assert align is not None and stub.align(stub.stream.color) is not None
    i = real.intrinsics()
    i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = 640, 480, 615.0, 615.0, 320.0, 240.0
    si = stub.intrinsics()
    si.width, si.height, si.fx, si.fy, si.ppx, si.ppy = 640, 480, 615.0, 615.0, 320.0, 240.0
    for px, d in [((100.0, 50.0), 0.5), ((600.0, 400.0), 1.2)]:
        r = real.rs2_deproject_pixel_to_point(i, list(px), d)
        s = stub.rs2_deproject_pixel_to_point(si, list(px), d)
        assert s == pytest.approx(r, abs=1e-6)
        assert stub.rs2_project_point_to_pixel(si, s) == pytest.approx(
            real.rs2_project_point_to_pixel(i, r), abs=1e-4)


def test_realsense_backend_reports_the_missing_device():
    from app.config import load_settings
    from collector.camera import CameraError, capture_frame

    if len(real.context().query_devices()) > 0:  # pragma: no cover - lab machine
        pytest.skip("a RealSense is connected; the no-device path cannot be exercised")
    with pytest.raises(CameraError, match="no RealSense device"):
        capture_frame(load_settings(camera="realsense"))
