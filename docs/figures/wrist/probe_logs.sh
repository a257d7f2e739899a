#!/usr/bin/env bash
# Regenerates docs/figures/wrist/successors_per_interval.txt, wrist_dump.txt and fragile_laws.txt.
# Regenerates this session's probe logs (run from the repo root). 1 thread each, one at a time.
set -u
P=build/tests/bench/insat-scvx-probe
out=docs/figures/wrist
run() { echo "\$ $*"; "$@" 2>&1 | grep -v "^\[" ; }
{
for s in 0 0.003; do for sc in gen3_shelf_to_table gen3_cabinets planar_ledge; do
  run $P configs/scenarios/$sc.xml --successors 0.2 --iterations 0 --backend ipm --first-feasible --torque-headroom 0.95 --goal-tolerance 0.05 --acceleration-window 0.02 --slip-regularization $s
done; done
} > $out/successors_per_interval.txt
{
for s in 0 0.003; do
  run $P configs/scenarios/gen3_shelf_to_table.xml --target "0.0 0.828108 0.0 0.908552 0.0 1.404932 0.2" --iterations 0 --backend ipm --torque-headroom 0.95 --goal-tolerance 0.05 --acceleration-window 0.02 --slip-regularization $s --dump
done
run $P configs/scenarios/gen3_shelf_to_table.xml --target "0.2 0.828108 0.0 0.908552 0.0 1.404932 0.0" --iterations 0 --backend ipm --torque-headroom 0.95 --goal-tolerance 0.05 --acceleration-window 0.02 --slip-regularization 0.003 --dump
} > $out/wrist_dump.txt
{
for c in 0 1 2 4; do
  run $P configs/scenarios/gen3_shelf_to_table.xml --robustness $out/gen3_shelf_to_table_step0.2_fragile.json --torque-step-limit 0.2 --torque-headroom 0.95 --law-torque-scale $c
done
} > $out/fragile_laws.txt
