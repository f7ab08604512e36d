#!/usr/bin/env bash
# Issue 12: where a default WLTC 3b run spends its time. Samples `brakeblend run` (series by
# default, summary and the 100 Hz time series, figures off) with `perf record` and prints each
# thread's share and its ten hottest functions (the time-series writer runs on its own thread,
# `timeseries.csv`).
#
#   scripts/profile_wltc.sh [STRATEGY [EXTRA run ARGS...]]   e.g. `scripts/profile_wltc.sh series --plant-dt 0.01`
#
# Needs perf (Debian package linux-perf) on a machine that allows sampling.
set -euo pipefail
cd "$(dirname "$0")/.."
strategy=${1:-series}
[ $# -gt 0 ] && shift
cargo build --release --quiet
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
perf record -q -o "$dir/perf.data" target/release/brakeblend run --strategy "$strategy" --no-figures \
  --out "$dir/run" "$@" > /dev/null 2>&1
echo "Threads, share of all samples:"
perf report -i "$dir/perf.data" --stdio --sort comm 2>/dev/null | grep '%' | awk '{print "  " $1 "  " $2}'
for comm in brakeblend timeseries.csv; do
  echo "Hottest functions of thread '$comm', share of all samples:"
  perf report -i "$dir/perf.data" --stdio --no-children --comm "$comm" --sort symbol 2>/dev/null \
    | grep '%' | head -10 | awk '{print "  " $1 "  " $3}'
done
