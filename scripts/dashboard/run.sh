#!/usr/bin/env bash
# The dashboard's browser test (issue 18): Debian's chromium driven by Playwright for Python
# against a real `kiln serve` on the bundled example. Self-installing: chromium from apt when
# missing, Playwright (which downloads no browser here: it is pointed at /usr/bin/chromium),
# OpenEXR and numpy from PyPI into a virtual environment under the target folder.
#
#   scripts/dashboard/run.sh [--kiln PATH] [--out DIR]
#
# Default binary: $CARGO_TARGET_DIR/debug/kiln (what `cargo test --workspace` leaves), built
# when missing. Screenshots and a JSON report go to $CARGO_TARGET_DIR/dashboard/.
set -euo pipefail
cd "$(dirname "$0")/../.."
target=${CARGO_TARGET_DIR:-target}
out="$target/dashboard"
kiln="$target/debug/kiln"
while [ $# -gt 0 ]; do
  case "$1" in
    --kiln) kiln=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "usage: $0 [--kiln PATH] [--out DIR]" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"

if [ ! -x /usr/bin/chromium ]; then
  echo "== installing Debian's chromium"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  apt-get install -y -q --no-install-recommends chromium fonts-dejavu-core
fi

venv="$target/dashboard/venv"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import playwright, OpenEXR, numpy' 2>/dev/null; then
  echo "== installing Playwright, OpenEXR and numpy into $venv"
  python3 -m venv "$venv"
  # No browser download: the test launches /usr/bin/chromium.
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 "$venv/bin/pip" install -q --disable-pip-version-check \
    'playwright>=1.49,<2' 'OpenEXR>=3.3,<4' 'numpy>=1.26,<3'
fi

if [ ! -x "$kiln" ]; then
  echo "== building kiln"
  cargo build -p kiln --locked
fi

exec "$venv/bin/python" scripts/dashboard/test_dashboard.py --kiln "$kiln" --out "$out" \
  --openapi proto/openapi.yaml --chromium /usr/bin/chromium
