#!/usr/bin/env bash
# Set up everything affordance_ros needs on a fresh Debian/Ubuntu machine that
# has Python 3.11 and apt: the Debian packages, a virtual environment in .venv
# with the pinned requirements, and a colcon build of the package into
# install/ (so `ros2 run`-style lookups work). Safe to run again: each step is
# skipped when it is already done.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

log() { printf '[setup] %s\n' "$*"; }

# 1. Debian packages ---------------------------------------------------------
apt_pkgs=(libusb-1.0-0 chromium iproute2 iptables)   # libusb: Open3D's shared library links against it; chromium: the pilot page's browser test
# iproute2, iptables: network namespaces, links and random packet loss of the across-machines tests (test/test_across_hosts.py)
command -v npm >/dev/null 2>&1 || apt_pkgs+=(nodejs npm)           # builds the pilot page (web/)
missing=()
for p in "${apt_pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  log "apt-get install ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null 2>&1 || {
    $SUDO apt-get update >/dev/null
    $SUDO apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null
  }
fi

# 2. Python virtual environment ----------------------------------------------
PY=${PYTHON:-python3.11}
if [ ! -x .venv/bin/python ]; then
  log "creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
stamp=.venv/.requirements.sha256
want=$(sha256sum requirements.txt | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  log "pip install -r requirements.txt (about a minute on a fresh machine)"
  .venv/bin/python -m pip install -q --upgrade "pip>=24" 2> >(grep -v "^WARNING: Location" >&2)
  .venv/bin/python -m pip install -q -r requirements.txt 2> >(grep -v "^WARNING: Location" >&2)
  echo "$want" > "$stamp"
fi

# 3. The pilot page: npm packages pinned in web/package-lock.json, bundled into web/dist ----------------
page_stamp=$(cat web/package-lock.json web/src/* | sha256sum | cut -d' ' -f1)
if [ "$(cat web/dist/.sha256 2>/dev/null)" != "$page_stamp" ]; then
  log "npm ci + build of the pilot page into web/dist"
  ( cd web && npm ci --no-audit --no-fund >/dev/null 2>&1 && npm run build >/dev/null 2>&1 ) || {
    echo "[setup] npm ci / build of web/ failed" >&2; exit 1; }
  echo "$page_stamp" > web/dist/.sha256
fi

# 4. colcon build of the package into install/ ---------------------------------
# Skipped when nothing under the package changed since the last build.
src_stamp=$(find package.xml setup.py setup.cfg resource affordance_ros config msg_defs web/dist \
  -type f ! -name '*.pyc' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat install/.affordance_ros.sha256 2>/dev/null)" != "$src_stamp" ]; then
  log "colcon build into install/"
  mkdir -p build
  ( source .venv/bin/activate
    colcon --log-base build/colcon-log build --base-paths . --build-base build \
      --install-base install >/dev/null 2>build/colcon.err ) || {
    cat build/colcon.err >&2; exit 1; }
  echo "$src_stamp" > install/.affordance_ros.sha256
fi
log "ready: .venv and install/ are up to date"
