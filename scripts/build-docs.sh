#!/usr/bin/env bash
# The documentation site: executes the example notebooks and builds the site with Sphinx,
# failing on any warning or broken reference. Needs the docs extra (pip install ".[docs]")
# and bearingrs importable. Writes site-build/html/index.html (or OUT/html with an argument).
set -euo pipefail
cd "$(dirname "$0")/.."
exec python3 scripts/build_docs.py "$@"
