#!/usr/bin/env bash
# scripts/trr, scripts/fig8 and scripts/plan-limits on a real plan (the baseline on gen3_cabinets_freespace, ~3 s):
# TRR of a plan against itself is 0, a shifted start is refused, Fig. 8 is written, bad input fails.
set -euo pipefail
root=$1
build=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$build/client/insat-plan" "$root/configs/scenarios/gen3_cabinets_freespace.xml" --planner baseline --quiet \
  --out "$tmp/plan.json" >/dev/null
grep -q '"status": *"solved"' "$tmp/plan.json" || fail "the baseline did not solve gen3_cabinets_freespace"

out=$("$root/scripts/trr" "$tmp/plan.json" "$tmp/plan.json" --json "$tmp/trr.json")
grep -q 'TRR (rms) = 0.000' <<<"$out" || fail "TRR of a plan against itself is not 0: $out"
python3 - "$tmp/trr.json" "$tmp/plan.json" <<'PY' || fail "trr --json numbers"
import json, math, sys
r = json.load(open(sys.argv[1])); p = json.load(open(sys.argv[2]))
u, dt = p["u"], p["dt"]
rms = math.sqrt(sum(dt * sum(x * x for x in ui) for ui in u) / (len(u) * dt))
assert abs(r["tau_c"]["rms"] - rms) < 1e-9, (r["tau_c"]["rms"], rms)
assert r["trr"]["rms"] == 0.0 and r["trr"]["l2"] == 0.0
# The contact fractions are the plan's own: really in contact (distance <= 0) and within 2 mm.
assert r["tau_c"]["in_contact_fraction"] == p["in_contact_fraction"]
assert r["tau_c"]["contact_fraction"] == p["contact_fraction"]
PY
expected_contact=$(python3 -c "import json,sys; p=json.load(open(sys.argv[1])); print(f\"in contact {100*p['in_contact_fraction']:.0f} % of the intervals at distance ≤ 0, within 2 mm {100*p['contact_fraction']:.0f} %\")" "$tmp/plan.json")
grep -qF "$expected_contact" <<<"$out" || fail "trr does not name the real contact fraction ($expected_contact): $out"

# A plan whose torques are scaled by 1.5 has TRR 0.5 against the original (the norm is linear).
python3 - "$tmp/plan.json" "$tmp/scaled.json" "$tmp/shifted.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
s = dict(p); s["u"] = [[1.5 * x for x in ui] for ui in p["u"]]
json.dump(s, open(sys.argv[2], "w"))
q = dict(p); q["q"] = [list(x) for x in p["q"]]; q["q"][0][0] += 0.5
json.dump(q, open(sys.argv[3], "w"))
PY
out=$("$root/scripts/trr" "$tmp/plan.json" "$tmp/scaled.json")
grep -q 'TRR (rms) = 0.500' <<<"$out" || fail "TRR of 1.5x torques is not 0.5: $out"
if "$root/scripts/trr" "$tmp/plan.json" "$tmp/shifted.json" >"$tmp/err" 2>&1; then fail "a different start was accepted"; fi
grep -q "start states differ" "$tmp/err" || fail "no reason for the refused start: $(cat "$tmp/err")"
if "$root/scripts/trr" "$tmp/plan.json" "$root/README.md" >/dev/null 2>&1; then fail "a non-JSON plan was accepted"; fi

"$root/scripts/fig8" "$tmp/plan.json" --out "$tmp/fig8.png" >/dev/null
[[ $(stat -c %s "$tmp/fig8.png") -gt 10000 ]] || fail "fig8 wrote no figure"
head -c 8 "$tmp/fig8.png" | od -An -tx1 | grep -q "89 50 4e 47" || fail "fig8 output is not a PNG"
# fig8's per-phase RMS torques (the paper's Fig. 8 observation): 1.5x the torques give 1.5x every RMS; a
# threshold above every torque marks every joint quiet, none below them.
"$root/scripts/fig8" "$tmp/plan.json" --out "$tmp/fig8.png" --table "$tmp/phases.md" >/dev/null
"$root/scripts/fig8" "$tmp/scaled.json" --out "$tmp/fig8s.png" --table "$tmp/phases_scaled.md" --quiet 1e9 >/dev/null
/usr/bin/python3 - "$tmp/phases.md" "$tmp/phases_scaled.md" "$tmp/plan.json" <<'PY' || fail "fig8's per-phase table is wrong"
import json, sys
def rows(path):
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in open(path) if line.startswith("| 1 ")]
a, b = rows(sys.argv[1]), rows(sys.argv[2])
assert len(a) == 1 and len(b) == 1, (a, b)  # the free-space baseline: one phase, the whole plan
ra, rb = [float(x) for x in a[0][3:-1]], [float(x) for x in b[0][3:-1]]
# Independently from plan.json: each joint's RMS over the plan, and the joints under 5 % of their limit.
plan = json.load(open(sys.argv[3]))
u, names, limit = plan["u"], plan["joint_names"], plan["torque_limit"]
rms = [(sum(x[j] ** 2 for x in u) / len(u)) ** 0.5 for j in range(len(names))]
assert all(abs(x - y) <= 0.005 + 1e-9 for x, y in zip(ra, rms)), (ra, rms)  # the table rounds to 0.01
quiet = [names[j] for j in range(len(names)) if rms[j] < 0.05 * limit[j]]
assert a[0][-1] == (", ".join(quiet) if quiet else "—"), (a[0][-1], quiet)
assert all(abs(y - 1.5 * x) <= 0.0125 + 1e-9 for x, y in zip(ra, rb)), (ra, rb)  # both rounded to 0.01
assert b[0][-1].count("joint_") == len(rb), b  # every joint quiet under a threshold above every torque
PY
echo '{"status": "no_path", "message": "x"}' >"$tmp/none.json"
if "$root/scripts/fig8" "$tmp/none.json" --out "$tmp/none.png" >/dev/null 2>&1; then fail "fig8 drew an unsolved plan"; fi
# scripts/plan-limits computes the largest torque step from the plan's torques as the validator does.
row=$("$root/scripts/plan-limits" "$tmp/plan.json" | tail -1)
step=$(echo "$row" | awk -F'|' '{gsub(/ /, "", $7); print $7}')
want=$(python3 -c "import json; print('%.3f' % json.load(open('$tmp/plan.json'))['max_torque_step_ratio'])")
[[ "$step" == "$want" ]] || fail "plan-limits' torque step $step is not plan.json's $want ($row)"
if "$root/scripts/plan-limits" "$tmp/none.json" >/dev/null 2>&1; then fail "plan-limits read a plan without states"; fi
echo "evaluation scripts: ok"
