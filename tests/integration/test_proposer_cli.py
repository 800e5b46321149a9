"""``softgrasp propose DIR [--top N] [--json]`` on a replay folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli import main
from collector.camera import make_scene, render_scene, write_replay
from collector.geometry import Pose


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    frames = [render_scene(make_scene([n], seed=2)) for n in ("005_tomato_soup_can", "box_80x50x60")]
    return write_replay(tmp_path_factory.mktemp("rp") / "replay", frames,
                        objects=["005_tomato_soup_can", "box_80x50x60"])


def test_json_output_ranks_grasps_per_frame(replay, capsys):
    assert main(["propose", str(replay), "--top", "7", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["proposer"] == "builtin" and len(doc["frames"]) == 2
    for fr in doc["frames"]:
        g = fr["grasps"]
        assert len(g) == 7
        assert [x["rank"] for x in g] == list(range(1, 8))
        assert all(a["score"] >= b["score"] for a, b in zip(g, g[1:], strict=False))
        for x in g:
            pose = Pose.from_array7(x["pose"])  # valid, unit quaternion
            assert x["pose"][0] >= 0
            assert 0.2 < pose.xyz[2] < 0.75  # camera frame: in front of the lens
            assert 0 < x["width"] <= 0.1 and 0 < x["depth"] <= 0.04 + 1e-9


def test_text_output_and_single_frame(replay, capsys):
    assert main(["propose", str(replay), "--top", "3", "--frame", "1"]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert lines[0] == "frame 1: 3 grasps"
    assert "pose [qw,qx,qy,qz,tx,ty,tz]" in lines[1]
    rows = lines[2:]
    assert len(rows) == 3 and rows[0].split()[0] == "1"
    pose = [float(v) for v in rows[0].split("[")[1].rstrip("]").split(",")]
    assert len(pose) == 7 and np.isclose(np.linalg.norm(pose[:4]), 1.0, atol=1e-3)


def test_bad_arguments_are_clean_errors(replay, tmp_path, capsys):
    assert main(["propose", str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err
    assert main(["propose", str(replay), "--top", "0"]) == 2
    assert "--top" in capsys.readouterr().err
    assert main(["propose", str(replay), "--frame", "9"]) == 2
    assert "--frame" in capsys.readouterr().err
