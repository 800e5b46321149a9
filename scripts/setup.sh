#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian machine (or an existing checkout).
#   scripts/setup.sh          runtime: libusb, .venv, torch (if absent), softgrasp
#   scripts/setup.sh --test   also: chromium, postgresql, the [test] extras
# torch: when .venv has no torch, torch==2.13.0 (CPU build) is installed first. A torch
# already in .venv (e.g. a CUDA build you installed yourself) is kept and pinned, never
# upgraded. See README "GPU".
set -euo pipefail
cd "$(dirname "$0")/.."
WANT_TEST=0
[[ "${1:-}" == "--test" ]] && WANT_TEST=1

SUDO=""
if [[ $(id -u) -ne 0 ]] && command -v sudo >/dev/null; then SUDO="sudo"; fi
apt_updated=0
apt_install() {
    if ! command -v apt-get >/dev/null; then
        echo "setup: apt-get not found; please install: $*" >&2; return 0
    fi
    if [[ $apt_updated -eq 0 ]]; then
        $SUDO apt-get update -qq; apt_updated=1
    fi
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@" >/dev/null
}

# open3d needs libusb-1.0 at import time.
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
    echo "setup: installing libusb-1.0-0 (needed by open3d)"
    apt_install libusb-1.0-0
fi
if [[ $WANT_TEST -eq 1 ]]; then
    if [[ ! -x /usr/bin/chromium ]]; then
        echo "setup: installing Debian chromium (browser tests)"
        apt_install chromium
    fi
    if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
        echo "setup: installing PostgreSQL server (multi-station storage tests)"
        apt_install postgresql
    fi
fi

PY=${PYTHON:-python3}
if [[ ! -x .venv/bin/python ]]; then
    echo "setup: creating .venv"
    "$PY" -m venv .venv
fi
VPY=.venv/bin/python

stamp=.venv/.softgrasp-installed
extras=""
[[ $WANT_TEST -eq 1 ]] && extras="[test]"
key="$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)$extras"
if [[ -f $stamp ]] && grep -qx "$key" "$stamp" && $VPY -c "import app, torch" 2>/dev/null; then
    exit 0
fi

$VPY -m pip install -q --upgrade pip >/dev/null
if ! $VPY -c "import torch" 2>/dev/null; then
    echo "setup: installing torch==2.13.0 (CPU build)"
    $VPY -m pip install -q "torch==2.13.0"
fi
TORCH_VER=$($VPY -W ignore -c "import torch; print(torch.__version__.split('+')[0])" 2>/dev/null)
pin=$(mktemp)
echo "torch==${TORCH_VER}" > "$pin"
echo "setup: installing softgrasp${extras} (torch ${TORCH_VER} kept)"
$VPY -m pip install -q -c "$pin" -e ".${extras}"
rm -f "$pin"
# A stamp for a test install also covers the runtime install.
echo "$key" > "$stamp"
[[ $WANT_TEST -eq 1 ]] && echo "${key%\[test\]}" >> "$stamp"
echo "setup: done"
