#!/usr/bin/env bash
# Usage: check_settings_doc.sh INSAT_PLAN docs/settings.md — the doc's table is what --list-settings prints.
set -euo pipefail
if ! diff <("$1" --list-settings) <(sed -n '/^| key |/,$p' "$2"); then
  echo "$2 is not what insat-plan --list-settings prints: regenerate its table (docs/settings.md says how)" >&2
  exit 1
fi
