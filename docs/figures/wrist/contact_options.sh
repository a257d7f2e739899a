#!/usr/bin/env bash
# The shelf's first edges under Eq. 8c per interval with other MuJoCo contact options (an experiment on a
# temporary copy of the scenario; the scenario files are not changed). Run from the repo root; writes
# docs/figures/wrist/contact_options.txt.
set -u
f=configs/scenarios/_contact_options_experiment.xml
trap 'rm -f "$f"' EXIT
{
for v in "" 'cone="elliptic"' 'cone="elliptic" impratio="10"' 'noslip_iterations="10"'; do
  sed "s|<option timestep=\"0.002\" integrator=\"Euler\"|<option timestep=\"0.002\" integrator=\"Euler\" $v|" \
    configs/scenarios/gen3_shelf_to_table.xml > "$f"
  echo "# gen3_shelf_to_table with <option ... $v>"
  echo "\$ build/tests/bench/insat-scvx-probe $f --successors 0.2 --iterations 0 --backend ipm --first-feasible --torque-headroom 0.95 --goal-tolerance 0.05 --acceleration-window 0.02 --slip-regularization 0.003"
  build/tests/bench/insat-scvx-probe "$f" --successors 0.2 --iterations 0 --backend ipm --first-feasible --torque-headroom 0.95 \
    --goal-tolerance 0.05 --acceleration-window 0.02 --slip-regularization 0.003 2>&1 | grep -v "^\["
done
} > docs/figures/wrist/contact_options.txt
