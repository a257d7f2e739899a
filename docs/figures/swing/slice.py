#!/usr/bin/python3
"""The swing of the default gen3_shelf_to_table plan as a task of its own (an experiment, docs/BENCHMARKS.md,
"Twenty-eighth session"): writes configs/scenarios/_swing_experiment.xml (the scenario with its start and goal
keyframes at the plan's states at --begin and --end, velocities included) and a plan.json of that slice
(its states, torques, feedback gains and contacts), so that `insat-scvx-probe ... --optimize-plan` runs SCvx
on the free-space swing alone. Run from the repo root; delete the scenario copy afterwards."""
import argparse
import json
import re

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--plan", default="docs/figures/defaults/gen3_shelf_to_table.json")
parser.add_argument("--scenario", default="configs/scenarios/gen3_shelf_to_table.xml")
parser.add_argument("--begin", type=float, default=1.80, help="[s] (the default plan's lift-off from the shelf board)")
parser.add_argument("--end", type=float, default=5.92, help="[s] (its touch-down on the table)")
parser.add_argument("--out-plan", default="swing.json")
parser.add_argument("--out-scenario", default="configs/scenarios/_swing_experiment.xml")
args = parser.parse_args()

p = json.load(open(args.plan))
dt = p["dt"]
a, b = int(round(args.begin / dt)), int(round(args.end / dt))
s = dict(p)
s["q"], s["qd"], s["u"] = p["q"][a:b + 1], p["qd"][a:b + 1], p["u"][a:b]
s["t"] = [x - p["t"][a] for x in p["t"][a:b + 1]]
s["contact"] = p["contact"][a:b]
s["feedback"] = dict(p["feedback"], K=p["feedback"]["K"][a:b])
json.dump(s, open(args.out_plan, "w"))
fmt = lambda v: " ".join(f"{x:.9g}" for x in v)
xml = open(args.scenario).read()
xml = re.sub(r'<key name="start"[^>]*/>', f'<key name="start" qpos="{fmt(p["q"][a])}" qvel="{fmt(p["qd"][a])}"/>', xml)
xml = re.sub(r'<key name="goal"[^>]*/>', f'<key name="goal" qpos="{fmt(p["q"][b])}" qvel="{fmt(p["qd"][b])}"/>', xml)
open(args.out_scenario, "w").write(xml)
print(f"slice: intervals {a}..{b} ({args.begin}..{args.end} s), contacts in it: {sorted({c for cs in s['contact'] for c in cs}) or 'none'}")
