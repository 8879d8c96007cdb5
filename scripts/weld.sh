#!/usr/bin/env bash
# The main job: set up the workspace if needed, then run the default weld (Fig. 7 of the
# paper: PE-HD / EN AW-6082-T6, 450 mm/min, 2000 N, 240 °C) with every node in one process.
# Usage: bash scripts/weld.sh [fpj-weld options...]   (bash scripts/weld.sh --help)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
cd "$ROOT"
# shellcheck disable=SC1091
source scripts/env.sh
exec fpj-weld "$@"
