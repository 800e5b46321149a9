"""Settings from SOFTGRASP_* variables, and the CLI surface of the foundation."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import COMMANDS, build_parser, main
from app.config import SettingsError, load_settings


def test_defaults_are_embedded_and_offline(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    for var in ("DATABASE_URL", "SOFTGRASP_DATABASE_URL", "SOFTGRASP_HOST"):
        monkeypatch.delenv(var, raising=False)
    s = load_settings()
    assert s.host == "127.0.0.1"
    assert (s.web_port, s.operator_port) == (8000, 8080)
    assert (s.camera, s.proposer, s.robot) == ("synthetic", "builtin", "sim")
    assert s.db_url == f"sqlite:///{(tmp_path / 'data' / 'softgrasp.db').resolve()}"


def test_environment_and_dotenv(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    (tmp_path / ".env").write_text("SOFTGRASP_WEB_PORT=9001\nSOFTGRASP_CAMERA=replay\n")
    monkeypatch.setenv("SOFTGRASP_OPERATOR_PORT", "9002")
    monkeypatch.setenv("DATABASE_URL", "postgresql://u@localhost/softgrasp")
    s = load_settings()
    assert s.web_port == 9001 and s.operator_port == 9002 and s.camera == "replay"
    assert s.db_url == "postgresql://u@localhost/softgrasp"


@pytest.mark.parametrize(
    "var, value",
    [
        ("SOFTGRASP_WEB_PORT", "eighty"),
        ("SOFTGRASP_OPERATOR_PORT", "70000"),
        ("SOFTGRASP_CAMERA", "kinect"),
        ("SOFTGRASP_ROBOT", "ur5"),
        ("SOFTGRASP_MAX_UPLOAD_MB", "-1"),
        ("SOFTGRASP_DATABASE_URL", "not-a-url"),
    ],
)
def test_invalid_setting_names_the_variable(monkeypatch, tmp_path, var, value):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(var, value)
    with pytest.raises(SettingsError) as info:
        load_settings()
    assert var in str(info.value)


def test_every_command_is_listed_and_has_help(capsys):
    parser = build_parser()
    help_text = parser.format_help()
    for name in COMMANDS:
        assert name in help_text
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0
        out = capsys.readouterr().out
        assert "usage: softgrasp" in out and name in out


def test_bad_setting_is_a_clean_cli_error(tmp_path):
    env = {"SOFTGRASP_WEB_PORT": "eighty", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "serve"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert "SOFTGRASP_WEB_PORT" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_static_files_are_packaged():
    from static import static_dir

    assert (static_dir() / "index.html").is_file()
    assert Path(static_dir()).name == "static"
