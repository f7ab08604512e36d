#!/usr/bin/env bash
# Issue 12: where a warm-started NMPC solve spends its time, as instruction counts (callgrind
# counts instructions, so the shares do not depend on the machine's load). Solves the bench's
# hard-braking instance (`benches/nmpc.rs`, N = 10, default settings) 5000 times and prints
# the functions with the largest inclusive and exclusive shares of that loop. The second
# argument is the prediction model (docs/nmpc.md §1.2): the default one-step scheme or
# `sdirk2`, at the instance's speed's substeps.
#
#   scripts/profile_nmpc.sh [battery|slip] [linearly_implicit_euler|sdirk2]
set -euo pipefail
cd "$(dirname "$0")/.."
instance=${1:-slip}
prediction=${2:-linearly_implicit_euler}
bin=$(cargo bench --bench nmpc --no-run --message-format=json 2>/dev/null \
  | python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "nmpc" and m.get("executable"):
        print(m["executable"])')
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
NMPC_PROFILE_INSTANCE=$instance NMPC_PROFILE_PREDICTION=$prediction valgrind --tool=callgrind --callgrind-out-file="$out/cg.out" \
  --toggle-collect='*profile_solves*' "$bin" 2> "$out/valgrind.log"
total=$(callgrind_annotate "$out/cg.out" | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
echo "instructions in profile_solves: $total"
# Only the solver's own functions inclusive (the callers above profile_solves are 100 %);
# exclusive, everything. `sed -n` rather than `head`: no SIGPIPE under pipefail.
echo "--- inclusive, the solver's functions (share of the loop) ---"
callgrind_annotate --inclusive=yes --threshold=99 "$out/cg.out" \
  | grep -E '^ *[0-9,]+ .*brakeblend::' | grep -v '\[' | sed -n '1,20p'
echo "--- exclusive ---"
callgrind_annotate --threshold=99 "$out/cg.out" | grep -E '^ *[0-9,]+ ' | grep -v 'PROGRAM TOTALS' | sed -n '1,25p'
