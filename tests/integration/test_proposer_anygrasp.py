"""AnyGrasp adapter: routed to the SDK when importable, a clear error when not.

The SDK is licensed, hardware-bound software (CUDA, MinkowskiEngine, a licence tied to the
machine), so a tiny fake ``gsnet`` / ``anygrasp_sdk`` module is injected into
``sys.modules`` behind the SDK's real interface: ``AnyGrasp(cfg); load_net();
get_grasp(points, colors, lims, apply_object_mask, dense_grasp, collision_detection)`` and
the newer ``create_detector(cfg)``. It returns graspnetAPI-style objects with a
``grasp_group_array``.
"""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from app.cli import main
from collector.camera import make_scene, render_scene, write_replay
from collector.grasping import (
    AnyGraspAdapter,
    AnyGraspUnavailable,
    GraspGroup,
    get_proposer,
    propose_for_frame,
)


class _FakeGG:  # graspnetAPI.GraspGroup stand-in: only the array
    def __init__(self, arr):
        self.grasp_group_array = arr


def _fake_module(name: str, style: str, calls: list):
    mod = types.ModuleType(name)

    class Net:
        def __init__(self, cfg):
            calls.append(("init", cfg))
            self.loaded = False

        def load_net(self):
            calls.append(("load_net",))
            self.loaded = True

        def get_grasp(self, points, colors, lims=None, apply_object_mask=True,
                      dense_grasp=False, collision_detection=True):
            calls.append(("get_grasp", points.dtype, colors.dtype, lims, apply_object_mask,
                          dense_grasp, collision_detection))
            if len(points) == 0:
                return None, None
            c = points.mean(axis=0)
            rows = []
            for k, s in enumerate((0.3, 0.9, 0.6)):
                row = np.zeros(17)
                row[0], row[1], row[2], row[3] = s, 0.05, 0.02, 0.02
                row[4:13] = np.eye(3).reshape(-1)
                row[13:16] = c + [0.05 * k, 0, 0]
                rows.append(row)
            return _FakeGG(np.array(rows)), "cloud"

    if style == "class":
        mod.AnyGrasp = Net
    else:
        def create_detector(cfg):
            net = Net(cfg)
            net.load_net()
            return net

        mod.create_detector = create_detector
    return mod


@pytest.fixture
def checkpoint(tmp_path):
    p = tmp_path / "checkpoint_detection.tar"
    p.write_bytes(b"fake")
    return p


@pytest.mark.parametrize("module,style", [("gsnet", "class"), ("anygrasp_sdk", "factory")])
def test_adapter_routes_the_call_and_converts(monkeypatch, checkpoint, module, style):
    for m in ("gsnet", "anygrasp_sdk"):
        monkeypatch.delitem(sys.modules, m, raising=False)
    calls: list = []
    monkeypatch.setitem(sys.modules, module, _fake_module(module, style, calls))
    if module == "anygrasp_sdk":  # gsnet absent → the adapter falls through to the next
        monkeypatch.setitem(sys.modules, "gsnet", None)
    ag = get_proposer("anygrasp", checkpoint_path=checkpoint, max_gripper_width=0.2)
    assert isinstance(ag, AnyGraspAdapter) and ag.module_name == module
    assert calls[0][0] == "init" and calls[1] == ("load_net",)
    cfg = calls[0][1]
    assert cfg.checkpoint_path == str(checkpoint)
    assert cfg.max_gripper_width == pytest.approx(0.1)  # clamped to the SDK's maximum
    pts = np.random.default_rng(0).uniform(-0.1, 0.1, (100, 3)) + [0, 0, 0.5]
    gg, cloud = ag.get_grasp(pts, np.full((100, 3), 128.0), lims=[-1, 1, -1, 1, 0, 1],
                             dense_grasp=True)
    assert isinstance(gg, GraspGroup) and len(gg) == 3 and cloud == "cloud"
    last = calls[-1]
    assert last[1] == np.float32 and last[2] == np.float32  # SDK wants float32
    assert last[3] == [-1, 1, -1, 1, 0, 1] and last[5] is True
    np.testing.assert_allclose(gg.nms().sort_by_score().scores, [0.9, 0.6, 0.3])
    empty, _ = ag.get_grasp(np.zeros((0, 3)), None)
    assert len(empty) == 0  # the SDK's None becomes an empty group


def test_propose_for_frame_with_sdk(monkeypatch, checkpoint):
    calls: list = []
    monkeypatch.setitem(sys.modules, "gsnet", _fake_module("gsnet", "class", calls))
    ag = AnyGraspAdapter(checkpoint_path=checkpoint)
    frame = render_scene(make_scene(["005_tomato_soup_can"], seed=0))
    gg = propose_for_frame(frame, ag, top=2)
    assert len(gg) == 2 and gg.scores[0] == pytest.approx(0.9)


def test_missing_sdk_names_it_and_how_to_install(monkeypatch, checkpoint):
    monkeypatch.setitem(sys.modules, "gsnet", None)  # import gsnet → ImportError
    monkeypatch.setitem(sys.modules, "anygrasp_sdk", None)
    with pytest.raises(AnyGraspUnavailable, match="AnyGrasp SDK is not installed") as exc:
        get_proposer("anygrasp", checkpoint_path=checkpoint)
    assert "gsnet" in str(exc.value) and "anygrasp_sdk" in str(exc.value)
    assert "SOFTGRASP_PROPOSER=builtin" in str(exc.value)


def test_missing_checkpoint_is_named(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "gsnet", _fake_module("gsnet", "class", []))
    with pytest.raises(AnyGraspUnavailable, match="SOFTGRASP_ANYGRASP_CHECKPOINT"):
        AnyGraspAdapter(checkpoint_path=None)
    with pytest.raises(AnyGraspUnavailable, match="does not exist"):
        AnyGraspAdapter(checkpoint_path=tmp_path / "nope.tar")


def test_cli_with_anygrasp_configured_but_missing(monkeypatch, tmp_path, capsys):
    from app.config import get_settings

    frame = render_scene(make_scene(["005_tomato_soup_can"], seed=0))
    folder = write_replay(tmp_path / "replay", [frame])
    monkeypatch.setitem(sys.modules, "gsnet", None)
    monkeypatch.setitem(sys.modules, "anygrasp_sdk", None)
    monkeypatch.setenv("SOFTGRASP_PROPOSER", "anygrasp")
    get_settings.cache_clear()
    try:
        assert main(["propose", str(folder)]) == 2
    finally:
        get_settings.cache_clear()
    err = capsys.readouterr().err
    assert "AnyGrasp SDK is not installed" in err and "Traceback" not in err
