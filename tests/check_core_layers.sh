#!/usr/bin/env bash
# core/'s folders are layers (docs/ARCHITECTURE.md, "core/ components"): a file includes only headers of
# its own folder or of a lower one, qp < dynamics < optimization < plan < search, baseline < settings
# (search and baseline side by side: neither includes the other). Prints every include that runs the
# other way and fails if there is one.
set -euo pipefail
root=${1:?usage: check_core_layers.sh SOURCE_DIR}
declare -A rank=([qp]=0 [dynamics]=1 [optimization]=2 [plan]=3 [search]=4 [baseline]=4 [settings]=5)
bad=0
for file in "$root"/core/*/*.h "$root"/core/*/*.cc; do
  folder=$(basename "$(dirname "$file")")
  [[ -n "${rank[$folder]:-}" ]] || { echo "core/$folder/ is not a known layer ($file)"; bad=1; continue; }
  while IFS= read -r included; do
    [[ -n "${rank[$included]:-}" ]] || { echo "${file#"$root"/} includes core/$included/, not a known layer"; bad=1; continue; }
    if ((rank[$included] > rank[$folder])) || { ((rank[$included] == rank[$folder])) && [[ $included != "$folder" ]]; }; then
      echo "${file#"$root"/} (core/$folder/) includes core/$included/: a layer above or beside it"
      bad=1
    fi
  done < <(grep -oE '#include "core/[a-z_]+/' "$file" | sed -E 's|#include "core/([a-z_]+)/|\1|' || true)
done
flat=$(find "$root/core" -maxdepth 1 -name '*.h' -o -maxdepth 1 -name '*.cc' | head -1)
[[ -z "$flat" ]] || { echo "${flat#"$root"/}: a source file directly in core/, outside the layers"; bad=1; }
((bad == 0)) && echo "core/ layers: every include runs down (qp < dynamics < optimization < plan < search, baseline < settings)"
exit $bad
