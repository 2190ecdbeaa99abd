#!/usr/bin/env bash
# Every test: build and install the extension with its test extras, then the Rust tests,
# the stub check and pytest. Exits non-zero on any failure (pytest's "no tests" included).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet ".[test]"
# the HTML report is tested in a real browser: Debian's headless Chromium
if ! command -v chromium >/dev/null 2>&1; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
cargo test --workspace --quiet
# the team's phase protocol model-checked by loom: `--cfg loom` changes every crate's flags,
# so it builds in a directory of its own
RUSTFLAGS="--cfg loom" CARGO_TARGET_DIR=target/loom cargo test -p bearing-core --lib --quiet loom_model
python3 -m ruff check python tests scripts docs examples
python3 -m ruff format --check python tests scripts docs examples
python3 -m mypy.stubtest bearingrs._core --allowlist scripts/stubtest-allowlist.txt
python3 -m pytest -q
