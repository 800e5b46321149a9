"""`softgrasp capture` / `softgrasp objects` end to end, and replay folders on disk."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from app.cli import main
from app.config import get_settings, load_settings
from collector.camera import (
    ReplayError,
    ReplayFolder,
    capture_frame,
    read_replay,
    reset_replay_cursor,
    write_replay,
)


@pytest.fixture(autouse=True)
def _fresh_settings(monkeypatch):
    for k in ("SOFTGRASP_CAMERA", "SOFTGRASP_REPLAY_DIR"):
        monkeypatch.delenv(k, raising=False)
    get_settings.cache_clear()
    yield
    get_settings.cache_clear()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "soup"
    assert main(["capture", "record", str(out), "--object", "005_tomato_soup_can",
                 "--seed", "3", "--count", "2"]) == 0
    return out


def test_record_writes_a_replay_folder_that_reads_back_bit_identical(recorded):
    files = sorted(p.name for p in recorded.iterdir())
    assert files == ["000000_color.png", "000000_depth.png", "000000_labels.png",
                     "000001_color.png", "000001_depth.png", "000001_labels.png",
                     "frames.json", "intrinsics.json"]
    back = read_replay(recorded)
    for i, f in enumerate(back):
        orig = capture_frame(None, "005_tomato_soup_can", 3 + i)
        assert np.array_equal(f.depth, orig.depth) and f.depth.dtype == np.uint16
        assert np.array_equal(f.color, orig.color)
        assert np.array_equal(f.labels, orig.labels)
        assert f.intrinsics == orig.intrinsics and f.depth_scale == orig.depth_scale
        assert f.T_base_camera.isclose(orig.T_base_camera, atol=1e-12)
        assert f.scene_spec.to_dict() == orig.scene_spec.to_dict()
        assert f.source == "replay" and f.meta["object"] == "005_tomato_soup_can"
    # the files are what OpenCV reads: 16-bit depth, BGR colour
    d = cv2.imread(str(recorded / "000000_depth.png"), cv2.IMREAD_UNCHANGED)
    assert d.dtype == np.uint16 and np.array_equal(d, back[0].depth)
    c = cv2.imread(str(recorded / "000000_color.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(c[..., ::-1], back[0].color)
    # writing what was read gives the same bytes again
    again = recorded.parent / "again"
    write_replay(again, back, objects=["005_tomato_soup_can"] * 2)
    for name in ("000000_depth.png", "000001_color.png"):
        a = cv2.imread(str(again / name), cv2.IMREAD_UNCHANGED)
        b = cv2.imread(str(recorded / name), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(a, b)


def test_show_prints_the_summary(recorded, capsys):
    assert main(["capture", "show", str(recorded), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["frames"]) == 2
    f0 = out["frames"][0]
    frame = read_replay(recorded)[0]
    assert f0["valid_share"] == pytest.approx(frame.valid_fraction())
    assert f0["object_pixels"] == frame.object_pixel_count() > 1000
    assert 0.2 < f0["depth_min_m"] < f0["depth_max_m"] < 0.8
    assert main(["capture", "show", str(recorded)]) == 0
    text = capsys.readouterr().out
    assert "2 frame(s)" in text and "valid" in text and "object pixels" in text


def test_show_without_labels_counts_pixels_above_the_table(recorded, tmp_path, capsys):
    plain = tmp_path / "plain"
    plain.mkdir()
    for name in ("000000_depth.png", "000000_color.png", "intrinsics.json"):
        shutil.copy(recorded / name, plain / name)  # no frames.json, no labels
    assert main(["capture", "show", str(plain), "--json"]) == 0
    f0 = json.loads(capsys.readouterr().out)["frames"][0]
    truth = read_replay(recorded)[0].object_pixel_count()
    assert f0["object_pixels_from"] == "table plane"
    assert abs(f0["object_pixels"] - truth) < 0.1 * truth


def test_replay_backend_serves_the_recorded_frames(recorded, monkeypatch):
    reset_replay_cursor()
    s = load_settings(camera="replay", replay_dir=recorded)
    frames = read_replay(recorded)
    seq = [capture_frame(s) for _ in range(3)]
    assert np.array_equal(seq[0].depth, frames[0].depth)
    assert np.array_equal(seq[1].depth, frames[1].depth)
    assert np.array_equal(seq[2].depth, frames[0].depth)  # wraps round
    assert np.array_equal(capture_frame(s, seed=1).depth, frames[1].depth)
    # `capture record` from the replay camera copies it
    monkeypatch.setenv("SOFTGRASP_CAMERA", "replay")
    monkeypatch.setenv("SOFTGRASP_REPLAY_DIR", str(recorded))
    get_settings.cache_clear()
    out = recorded.parent / "copy"
    assert main(["capture", "record", str(out), "--object", "005_tomato_soup_can",
                 "--seed", "1"]) == 0
    assert np.array_equal(read_replay(out)[0].depth, frames[1].depth)


# --------------------------------------------------------------------------- bad input


def _copy(recorded, tmp_path):
    d = tmp_path / "bad"
    shutil.copytree(recorded, d)
    return d


def _show_error(d, capsys) -> str:
    assert main(["capture", "show", str(d)]) == 2
    return capsys.readouterr().err


def test_bad_replay_folders_get_errors_naming_the_file(recorded, tmp_path, capsys):
    d = _copy(recorded, tmp_path)
    depth = cv2.imread(str(d / "000001_depth.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(d / "000001_depth.png"), (depth // 4).astype(np.uint8))
    err = _show_error(d, capsys)
    assert "000001_depth.png" in err and "16-bit" in err

    d = _copy(recorded, tmp_path / "a")
    (d / "intrinsics.json").unlink()
    assert "intrinsics.json" in _show_error(d, capsys)

    d = _copy(recorded, tmp_path / "b")
    (d / "intrinsics.json").write_text("{ not json")
    err = _show_error(d, capsys)
    assert "intrinsics.json" in err and "JSON" in err

    d = _copy(recorded, tmp_path / "c")
    intr = json.loads((d / "intrinsics.json").read_text())
    del intr["fx"]
    (d / "intrinsics.json").write_text(json.dumps(intr))
    err = _show_error(d, capsys)
    assert "intrinsics.json" in err and "fx" in err

    d = _copy(recorded, tmp_path / "e")
    cv2.imwrite(str(d / "000000_depth.png"), np.zeros((480, 640), np.uint16))
    err = _show_error(d, capsys)
    assert "000000_depth.png" in err and "all pixels are 0" in err

    d = _copy(recorded, tmp_path / "f")
    color = cv2.imread(str(d / "000000_color.png"))
    cv2.imwrite(str(d / "000000_color.png"), color[:240, :320])
    err = _show_error(d, capsys)
    assert "000000_color.png" in err and "does not match" in err

    d = _copy(recorded, tmp_path / "g")
    (d / "frames.json").write_text('{"frames": 3}')
    assert "frames.json" in _show_error(d, capsys)


def test_record_bad_input_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["capture", "record", str(out), "--object", "not_an_object"]) == 2
    err = capsys.readouterr().err
    assert "not_an_object" in err and "--object" in err
    assert main(["capture", "record", str(out), "--object", "sphere_r25", "--count", "0"]) == 2
    assert "--count" in capsys.readouterr().err
    assert not out.exists()
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("mine")
    assert main(["capture", "record", str(busy), "--object", "sphere_r25"]) == 2
    assert sorted(p.name for p in busy.iterdir()) == ["keep.txt"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_write_replay_failure_leaves_no_partial_folder(tmp_path):
    f = capture_frame(None, "sphere_r25", 1)
    bad = capture_frame(None, "sphere_r25", 2)
    object.__setattr__(bad, "depth", np.zeros_like(bad.depth))  # all-zero frame
    with pytest.raises(Exception, match="frame 1.*all pixels are 0"):
        write_replay(tmp_path / "out", [f, bad])
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ReplayError, match="no frames"):
        write_replay(tmp_path / "out", [])
    with pytest.raises(ReplayError, match="not a folder"):
        ReplayFolder(tmp_path / "missing")


def test_realsense_camera_without_device_is_a_clear_cli_error(tmp_path, monkeypatch, capsys):
    pytest.importorskip("pyrealsense2")
    import pyrealsense2

    if len(pyrealsense2.context().query_devices()) > 0:  # pragma: no cover - lab machine
        pytest.skip("a RealSense is connected")
    monkeypatch.setenv("SOFTGRASP_CAMERA", "realsense")
    get_settings.cache_clear()
    assert main(["capture", "record", str(tmp_path / "r"), "--object", "sphere_r25"]) == 2
    assert "no RealSense device" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_objects_command_lists_the_library_as_json(capsys):
    out = subprocess.run([sys.executable, "-m", "app.cli", "objects", "--json"],
                         capture_output=True, text=True, check=True)
    rows = json.loads(out.stdout)
    assert len([r for r in rows if r["source"] == "ycb"]) == 78
    assert {"name", "category", "mass", "source", "mesh_ref"} <= set(rows[0])
    assert main(["objects", "--category", "spherical"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()[1:]
    assert lines and all("spherical" in ln for ln in lines)
