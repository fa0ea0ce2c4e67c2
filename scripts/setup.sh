#!/usr/bin/env bash
# One-step set-up and run for a fresh clone (see README):
#   bash scripts/setup.sh demo   # install, then render + validate the default scene
#   bash scripts/setup.sh test   # install, then run the test suite
# Idempotent. Installs into .venv beside this repository; as root with apt it
# installs Debian's libllvm19 when no usable libLLVM (>= 16) is found, and for `test` Debian's
# chromium (headless, for the report tests).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for c in python3.11 python3 python; do command -v "$c" >/dev/null 2>&1 && { PY=$c; break; }; done
fi
[ -n "$PY" ] || { echo "setup: no python3 found" >&2; exit 2; }

if [ ! -x .venv/bin/python ]; then
  if ! "$PY" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
      "$PY" -m venv .venv
    else
      echo "setup: '$PY -m venv' failed; install the venv module (Debian: python3-venv)" >&2; exit 2
    fi
  fi
fi
VPY="$ROOT/.venv/bin/python"
# Skip the pip resolver when nothing changed since the last successful install.
STAMP=.venv/.installed-$(sha1sum pyproject.toml | cut -c1-12)
if [ ! -f "$STAMP" ]; then
  "$VPY" -m pip install -q --upgrade pip >/dev/null
  "$VPY" -m pip install -q -e ".[test]"
  # FLIP is optional: the metrics work without it (reported as null).
  "$VPY" -m pip install -q -e ".[test,metrics]" || echo "setup: flip-evaluator not installed; FLIP will be omitted" >&2
  rm -f .venv/.installed-*; touch "$STAMP"
fi

# libLLVM >= 16 for llvm_ad_rgb (probed in a subprocess: LLVM 15 aborts).
if ! "$VPY" -m scenecompiler.mitsuba.variants >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: no usable libLLVM (>= 16); installing Debian's libllvm19" >&2
    (apt-get update -qq && apt-get install -y -qq libllvm19 >/dev/null) || echo "setup: libllvm19 could not be installed; falling back to scalar_rgb" >&2
  else
    echo "setup: no usable libLLVM (>= 16) and cannot install one; scalar_rgb will be used (slow)" >&2
  fi
fi
"$VPY" -m scenecompiler.mitsuba.variants || true

case "${1:-demo}" in
  demo)
    shift || true
    mkdir -p out
    "$ROOT/.venv/bin/scenecompiler" render scenes_usd/default.usda -o out/default.png "$@"
    "$ROOT/.venv/bin/scenecompiler" validate scenes_usd/default.usda --report out/report "$@"
    echo "setup: wrote out/default.png and out/report/report.html"
    ;;
  test)
    shift || true
    # Headless Chromium for the report tests (tests/report/test_browser.py), Debian's package, as libLLVM above.
    if ! command -v chromium >/dev/null 2>&1; then
      if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "setup: installing Debian's chromium (the report tests open reports in it)" >&2
        (apt-get update -qq && apt-get install -y -qq chromium >/dev/null) || echo "setup: chromium could not be installed; the browser tests will be skipped" >&2
      else
        echo "setup: chromium not found and cannot be installed (needs root and apt); the browser tests will be skipped" >&2
      fi
    fi
    exec "$VPY" -m pytest -q "$@"
    ;;
  *) echo "usage: bash scripts/setup.sh [demo|test] [args...]" >&2; exit 2 ;;
esac
