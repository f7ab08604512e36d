#!/usr/bin/env bash
# Mutation testing (issue 8): cargo-mutants injects one bug at a time into the plant, the
# metrics and the braking-quality metrics, the series strategy, the driver, the brake ECU and
# its supervisor, the cycle reader, the adaptive plant step, the vehicle file's validation,
# nmpc-actuators' and nmpc-bbw's OCPs, their shared Hessian kernel and their strategies, the
# R13-H distribution rules, the paper's OCP, prediction model, solver and strategy with the
# planner the three NMPCs share, and the constructors (functions named `new`, which
# cargo-mutants skips elsewhere; two groups), and runs only the tests that cover that code;
# a mutant no test catches is a gap in the evidence (docs/testing.md lists every survivor and
# what was done about it). Not part of the default test command.
#
#   scripts/mutants.sh                  every module below, one after the other
#   scripts/mutants.sh plant-step       one group (see MUTANT_GROUPS)
#   scripts/mutants.sh plant-step 1/4   one shard of a group (cargo-mutants --shard)
#
# Output: mutants.out-<group>/mutants.out/ (caught.txt, missed.txt, timeout.txt, unviable.txt).
# It builds with the `mutants` profile (Cargo.toml: opt-level 1, incremental) so that one
# mutant is an incremental rebuild of a few seconds to a minute, and needs
# `cargo install cargo-mutants --locked` (installed here if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo-mutants >/dev/null || cargo install cargo-mutants --locked

# group -> "files|test targets": the tests that exercise that code and run in seconds at
# opt-level 1 (the golden WLTC totals of `determinism` stand in for the slow whole-cycle suites).
declare -A MUTANT_GROUPS=(
  [plant-step]="src/plant/mod.rs|--lib --test=energy_audit --test=plant_physics --test=plant_defect_regressions --test=stops"
  [plant-parts]="src/plant/tire.rs src/plant/vehicle.rs src/plant/brake.rs src/plant/abs.rs|--lib --test=energy_audit --test=plant_physics --test=stops"
  [plant-motor-battery]="src/plant/motor.rs src/plant/battery.rs|--lib --test=plant_physics --test=properties --test=regression_loss_map_points --test=regression_nan_soc_interp"
  [metrics]="src/metrics.rs|--lib --test=energy_audit --test=stops --test=determinism"
  [series]="src/strategy/series.rs|--lib --test=stops --test=energy_audit --test=determinism"
  [driver]="src/driver.rs|--lib --test=drive_quality"
  [nmpc-actuators]="src/optimizer/actuator_ocp.rs src/strategy/nmpc_actuators.rs|--lib --test=nmpc_actuators"
  [nmpc-adjoint]="src/optimizer/adjoint.rs|--lib --test=nmpc_actuators --test=nmpc_bbw"
  [brake-by-wire]="src/braking_distribution.rs src/optimizer/bbw_ocp.rs src/strategy/nmpc_bbw.rs|--lib --test=nmpc_bbw"
  [nmpc-ocp]="src/optimizer/ocp.rs|--lib --test=nmpc_gradient --test=nmpc_doc_formula --test=nmpc_optimality --test=nmpc_problem_set"
  [nmpc-model]="src/optimizer/model.rs|--lib --test=nmpc_gradient --test=nmpc_doc_formula --test=nmpc_model_accuracy --test=nmpc_problem_set"
  [nmpc-solver]="src/optimizer/solver.rs|--lib --test=nmpc_optimality --test=nmpc_problem_set"
  [nmpc-strategy]="src/strategy/nmpc.rs src/strategy/planner.rs|--lib --test=nmpc_strategy"
  [braking-quality]="src/braking_quality.rs|--lib --test=stops --test=nmpc_actuators --test=nmpc_bbw"
  [ecu]="src/ecu.rs src/supervisor.rs|--lib --test=faults --test=stops --test=architecture"
  [cycle]="src/cycle.rs|--lib --test=cli --test=regression_cycle_uniform_lookup"
  [step-control]="src/sim/step_control.rs|--lib --test=adaptive_step"
  [config]="src/config/mod.rs|--lib --test=cli"
)
# cargo-mutants (27.1) leaves the body of every associated function named `new` unmutated,
# which would hide the checks and tables built there (the loss interpolant's node slopes, the
# cycle's and loss map's input checks, the actuator OCP's constants). This group runs on a scratch copy
# of the tree in which those files spell it `fn r#new` (the same function; cargo-mutants then
# mutates it) and only those bodies are mutated; line numbers are the repository's.
MUTANT_GROUPS[constructors]="src/optimizer/model.rs src/cycle.rs src/plant/motor.rs src/optimizer/actuator_ocp.rs src/plant/mod.rs src/plant/vehicle.rs|--lib --test=cli --test=nmpc_doc_formula --test=nmpc_actuators --test=plant_physics --test=regression_loss_map_points --test=regression_cycle_uniform_lookup"
# The other files with a `new` (the first group's six were run first, docs/testing.md).
MUTANT_GROUPS[constructors-rest]="src/braking_quality.rs src/drive_quality.rs src/driver.rs src/ecu.rs src/fault.rs src/metrics.rs src/optimizer/bbw_ocp.rs src/optimizer/ocp.rs src/optimizer/solver.rs src/plant/abs.rs src/plant/battery.rs src/plant/brake.rs src/provenance.rs src/sim/demand.rs src/sim/mod.rs src/sim/record.rs src/sim/step_control.rs src/strategy/friction.rs src/strategy/mod.rs src/strategy/nmpc.rs src/strategy/nmpc_actuators.rs src/strategy/nmpc_bbw.rs src/strategy/parallel.rs src/strategy/planner.rs src/strategy/series.rs src/supervisor.rs src/timeseries.rs src/vehicle_model.rs|--lib --test=faults --test=stops --test=cli --test=nmpc_strategy --test=nmpc_bbw --test=nmpc_actuators --test=properties"
ORDER=(series driver metrics braking-quality plant-parts plant-step plant-motor-battery ecu cycle step-control config nmpc-actuators nmpc-adjoint brake-by-wire nmpc-ocp nmpc-model nmpc-solver nmpc-strategy constructors constructors-rest)

run_group() {
  local group=$1 shard=${2:-}
  local spec=${MUTANT_GROUPS[$group]:?unknown group $group (one of ${ORDER[*]})}
  local files=${spec%%|*} tests=${spec#*|}
  local out="mutants.out-$group${shard:+-${shard/\//of}}"
  local args=(--profile mutants -j "${MUTANTS_JOBS:-2}" --timeout-multiplier 4 --minimum-test-timeout 60 --output "$PWD/$out")
  for f in $files; do args+=(-f "$f"); done
  # Which mutants stage 1 takes: the shard, and for the `constructors` groups only the `new`
  # bodies.
  local select=()
  local scratch=
  if [[ $group == constructors* ]]; then
    scratch=$(mktemp -d)
    git ls-files -z | xargs -0 cp --parents -t "$scratch"
    for f in $files; do sed -i -E 's/\bfn new([(<])/fn r#new\1/' "$scratch/$f"; done
    args+=(-d "$scratch")
    select+=(-F 'r#new( ->|$)')
  fi
  [[ -n $shard ]] && select+=(--shard "$shard")
  # Two stages. Stage 1 runs only the library's unit tests (an incremental build and about two
  # seconds of tests per mutant); stage 2 (`--iterate`) re-tests only stage 1's survivors
  # (missed or timed out, selected by their exact names) against the group's integration
  # tests. A mutant is caught if either stage catches it; the counts of both are in
  # "$out"/mutants.out/{previously_caught,caught,missed,timeout}.txt.
  # Exit status 2 means "some mutants missed": reported, not a script failure.
  # The CLI compare test runs the binary on four whole cycles: slow at opt-level 1, and the
  # library tests reach the same code.
  echo "== $group stage 1: $files; tests: --lib ${shard:+shard $shard}" >&2
  cargo mutants "${args[@]}" ${select[@]+"${select[@]}"} -C --lib -- -- --skip default_compare || { rc=$?; [[ $rc -eq 2 || $rc -eq 3 ]]; }
  # The survivors' names as one anchored regex (regex metacharacters escaped).
  local survivors
  survivors=$({ cat "$out"/mutants.out/{missed,timeout}.txt 2>/dev/null || true; } \
    | sed -e 's,[][\.*^$+?(){}|],\\&,g' -e 's/^/^/' -e 's/$/$/' | paste -sd'|' -)
  if [[ -z $survivors ]]; then
    echo "== $group stage 2: no survivors of stage 1" >&2
  else
    local stage2=(--iterate --re "$survivors")
    for t in $tests; do stage2+=(-C "$t"); done
    echo "== $group stage 2 (survivors of stage 1): tests: $tests" >&2
    cargo mutants "${args[@]}" "${stage2[@]}" -- -- --skip default_compare || { rc=$?; [[ $rc -eq 2 || $rc -eq 3 ]]; }
  fi
  [[ -z $scratch ]] || rm -rf "$scratch"
}

if [[ $# -ge 1 ]]; then
  run_group "$@"
else
  for g in "${ORDER[@]}"; do run_group "$g"; done
fi
