#!/usr/bin/env bash
# Issue 20: `cmake --install` into a temporary prefix gives a usable, self-contained installation.
#  1. every public header's #include "…" resolves inside PREFIX/include/insat (none needs this tree);
#  2. the installed programs run, find the installed scenarios by name (not this tree's), and still
#     do after the prefix is moved;
#  3. examples/downstream configures with find_package(insat) against PREFIX, builds, checks a task
#     as the service would (insat::service, insat::lcmtypes), and plans planar_ledge's last phase
#     through insat::core (a validated, robust plan: exit 0).
# Usage: install_test.sh SOURCE_DIR BUILD_DIR [--no-plan]
set -euo pipefail
src=${1:?usage: install_test.sh SOURCE_DIR BUILD_DIR [--no-plan]}
build=${2:?usage: install_test.sh SOURCE_DIR BUILD_DIR [--no-plan]}
plan=1
[[ "${3:-}" == "--no-plan" ]] && plan=0
work=$(mktemp -d "${TMPDIR:-/tmp}/insat-install-test.XXXXXX")
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
fail() { echo "install_test: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$prefix" >"$work/install.log" || { cat "$work/install.log"; fail "cmake --install failed"; }
echo "installed $(wc -l <"$build/install_manifest.txt") files into PREFIX"

# 1. Headers: each quoted include resolves within the installed include directories.
inc="$prefix/include/insat"
[[ -f "$inc/core/search/insat_planner.h" && -f "$inc/lcmtypes/insat/plan_t.hpp" ]] || fail "public headers missing under $inc"
bad=0
while IFS= read -r header; do
  while IFS= read -r included; do
    [[ -f "$inc/$included" || -f "$inc/lcmtypes/$included" || -f "$(dirname "$header")/$included" ]] ||
      { echo "  ${header#"$prefix"/} includes \"$included\": not installed"; bad=1; }
  done < <(sed -nE 's/^#include "([^"]+)".*/\1/p' "$header")
done < <(find "$inc" -name '*.h' -o -name '*.hpp')
((bad == 0)) || fail "installed headers include files that are not installed"
echo "headers: every #include \"…\" of $(find "$inc" -name '*.h' -o -name '*.hpp' | wc -l) installed headers resolves under include/insat"

# 2. Programs and data, from a directory with no scenarios, this tree's data out of reach by name.
for f in share/insat/scenarios/planar_ledge.xml share/insat/robots/planar5.xml share/java/insat_lcmtypes.jar \
         lib/cmake/insat/insatConfig.cmake lib/systemd/system/insat-server.service etc/insat/server.json; do
  [[ -f "$prefix/$f" ]] || fail "PREFIX/$f missing"
done
grep -q "^ExecStart=$prefix/bin/insat-server " "$prefix/lib/systemd/system/insat-server.service" ||
  fail "the unit's ExecStart does not name PREFIX/bin/insat-server"
cd "$work"
for p in insat-plan insat-server insat-client insat-bridge insat-inspect insat-render insat-lcm-spy; do
  "$prefix/bin/$p" --help >/dev/null || fail "$p --help failed"
done
"$prefix/bin/insat-inspect" "$prefix/share/insat/scenarios/planar_ledge.xml" >"$work/inspect.log" || fail "insat-inspect failed"
grep -q "planar_ledge" "$work/inspect.log" || fail "insat-inspect printed no planar_ledge"
# A name insat-plan cannot find lists where it looked: the installed scenarios, not this tree.
check_lookup() {  # $1: the installation's prefix
  set +e
  "$1/bin/insat-plan" no_such_scenario >"$work/lookup.log" 2>&1
  set -e
  grep -q "$1/share/insat/scenarios/no_such_scenario.xml" "$work/lookup.log" ||
    { cat "$work/lookup.log"; fail "insat-plan under $1 does not look up names in $1/share/insat/scenarios"; }
  grep -q "$src/configs" "$work/lookup.log" && fail "insat-plan under $1 looks in the source tree"
  return 0
}
check_lookup "$prefix"
mv "$prefix" "$work/moved"
check_lookup "$work/moved"
mv "$work/moved" "$prefix"
echo "programs: --help, insat-inspect on an installed scenario, names looked up in PREFIX/share/insat/scenarios (also once moved)"

# 3. The downstream example.
# With the library's own compiler flags (a sanitizer build's static libraries need its runtime).
cache_value() { sed -nE "s/^$1:[A-Z]+=(.*)/\1/p" "$build/CMakeCache.txt"; }
cmake -S "$src/examples/downstream" -B "$work/downstream" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_CXX_FLAGS="$(cache_value CMAKE_CXX_FLAGS)" -DCMAKE_EXE_LINKER_FLAGS="$(cache_value CMAKE_EXE_LINKER_FLAGS)" \
  >"$work/configure.log" ||
  { cat "$work/configure.log"; fail "examples/downstream does not configure against PREFIX"; }
cmake --build "$work/downstream" -j"${JOBS:-2}" >"$work/build.log" || { cat "$work/build.log"; fail "examples/downstream does not build"; }
echo "examples/downstream: configured with find_package(insat) against PREFIX and built"
"$work/downstream/check_task" | tee "$work/task.log" || fail "check_task: the installed service library refused the task"
grep -q "scenario $prefix/share/insat/scenarios/planar_ledge.xml, 5 joints" "$work/task.log" || fail "check_task did not resolve the installed scenario"
if ((plan)); then
  "$work/downstream/plan_ledge_last_phase" | tee "$work/run.log" || fail "plan_ledge_last_phase found no robust plan"
  grep -q "$prefix/share/insat/scenarios/planar_ledge.xml: solved" "$work/run.log" || fail "not the installed scenario"
fi
echo "install_test: passed"
