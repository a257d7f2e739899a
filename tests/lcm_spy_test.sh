#!/usr/bin/env bash
# Issue 20: lcm-spy decodes a live session. Starts Xvfb, lcm-spy with the insat types jar, an
# insat-server (its own channel prefix) and an insat-client task (a 3 s time limit: its task, ack,
# progress and final plan go by), then takes a screenshot from Xvfb's framebuffer. Passes when the
# Java process stayed up, loaded the insat types (none refused) and the window lists the channels
# that carried traffic (rows drawn in the table). The screenshot: BUILD_DIR/test-scratch/lcm_spy.png.
# Usage: lcm_spy_test.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=${1:?usage: lcm_spy_test.sh SOURCE_DIR BUILD_DIR}
build=${2:?usage: lcm_spy_test.sh SOURCE_DIR BUILD_DIR}
fail() { echo "lcm_spy_test: $*" >&2; exit 1; }
command -v Xvfb >/dev/null || fail "Xvfb is missing: scripts/setup installs xvfb"
work=$(mktemp -d "${TMPDIR:-/tmp}/insat-lcm-spy.XXXXXX")
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$work"; }
trap cleanup EXIT
url="udpm://239.255.76.67:7667?ttl=0"
prefix="SPYTEST$$_"

# A display of its own (-displayfd: Xvfb picks a free number and writes it).
Xvfb -displayfd 3 -screen 0 1000x300x24 -fbdir "$work" -nolisten tcp 3>"$work/display" 2>"$work/xvfb.log" &
pids+=($!)
for _ in $(seq 100); do [[ -s "$work/display" ]] && break; sleep 0.1; done
[[ -s "$work/display" ]] || { cat "$work/xvfb.log"; fail "Xvfb did not start"; }
export DISPLAY=":$(head -1 "$work/display")"

DISPLAY=$DISPLAY java -cp "/usr/share/java/lcm.jar:$build/lcmtypes/insat_lcmtypes.jar" lcm.spy.Spy --lcm-url="$url" \
  >"$work/spy.log" 2>&1 &
spy=$!
pids+=($spy)
"$build/server/insat-server" --channel-prefix "$prefix" --no-journal --threads 1 --quiet 2>"$work/server.log" &
pids+=($!)
sleep 3
(cd "$work" && "$build/client/insat-client" --channel-prefix "$prefix" submit planar_ledge --time-limit 3 --wait --quiet \
  >"$work/client.log" 2>&1) || true  # a timeout (exit 3) is the point: the channels carried a task and its plan
sleep 4
kill -0 "$spy" 2>/dev/null || { cat "$work/spy.log"; fail "lcm-spy exited"; }
cp "$work/Xvfb_screen0" "$work/shot.xwd"
mkdir -p "$build/test-scratch"
"$src/scripts/xwd-to-png" "$work/shot.xwd" "$build/test-scratch/lcm_spy.png"

types=$(sed -nE 's/^Found ([0-9]+) LCM types.*/\1/p' "$work/spy.log" | head -1)
# cancel_t and plan_request_t have the same fields, so the same LCM fingerprint: 10 .lcm files, 9 types.
[[ -n "$types" ]] && ((types >= 9)) || { cat "$work/spy.log"; fail "lcm-spy found ${types:-no} LCM types (expected 9)"; }
! grep -q "insat/" "$work/spy.log" || { cat "$work/spy.log"; fail "lcm-spy could not load an insat type"; }
grep -q "Timeout\|timeout\|time limit" "$work/client.log" || { cat "$work/client.log"; fail "the task was not answered"; }
# The table's rows: text lines below the header, each a channel that carried messages (LCM_SELF_TEST,
# then the server's status, the task, its ack, progress and plan).
rows=$(/usr/bin/python3 - "$build/test-scratch/lcm_spy.png" <<'PY'
import sys
import matplotlib.image as image
img = image.imread(sys.argv[1])[:, :, :3]
dark = (img.max(axis=2) < 0.35)[20:300, :160]   # the Channel column, below the header
lines = dark.sum(axis=1) > 0
# a row: text lines with at most 3 blank lines inside (an underscore stands apart from its letters)
print(sum(1 for i in range(len(lines)) if lines[i] and not lines[max(0, i - 4):i].any()))
PY
)
((rows >= 6)) || fail "the window shows $rows channel rows (expected LCM_SELF_TEST and the 5 insat channels: status, task, ack, progress, plan)"
echo "lcm_spy_test: lcm-spy up on $DISPLAY, $types types loaded, $rows channels listed; screenshot $build/test-scratch/lcm_spy.png"
