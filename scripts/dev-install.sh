#!/usr/bin/env bash
# Editable install for development: Python files are used from python/ as they are edited,
# and the extension is rebuilt with the quick `fastdev` profile (no LTO). Rerun after a
# change to the Rust code. Benchmarks need the release build of `pip install .`.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --no-build-isolation --no-deps -e . \
    --config-settings=build-args="--profile fastdev"
