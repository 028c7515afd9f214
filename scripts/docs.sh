#!/usr/bin/env bash
# Build the docs site (mkdocs.yml, pages under docs/) in strict mode: a broken link, a page
# missing from the nav or a warning of mkdocstrings fails the build. SITE_DIR picks the output.
set -euo pipefail
cd "$(dirname "$0")/.."
export NO_MKDOCS_2_WARNING=1  # Material's notice about its successor, printed on every build
.venv/bin/python -m mkdocs build --strict --site-dir "${SITE_DIR:-site}"
