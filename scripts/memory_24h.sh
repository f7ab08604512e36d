#!/usr/bin/env bash
# Issue 10: peak memory of a 24 h cycle run (the time series is streamed to disk; the run
# keeps a bounded copy for its figures). Prints the peak resident set size of `run` and of
# `compare` (four strategies) on a 24 h stop-and-go cycle recorded at the default 100 Hz.
#
#   scripts/memory_24h.sh [RECORD_HZ [COMMANDS]]   e.g. `scripts/memory_24h.sh 100 run`
#
# Needs /usr/bin/time (GNU time) and about 6 GB of disk at 100 Hz; `compare` takes about
# 12 minutes on a 2-core machine (four strategies, 8.64 million samples each).
set -euo pipefail
cd "$(dirname "$0")/.."
hz=${1:-100}
commands=${2:-run compare}
cargo build --release --quiet
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
# 720 repetitions of 120 s: 0 -> 60 km/h in 20 s, 40 s at 60 km/h, to rest in 20 s, 40 s stopped.
awk 'BEGIN { print "time_s,speed_kmh"; for (t = 0; t <= 86400; t++) { p = t % 120;
  v = p < 20 ? 3 * p : (p < 60 ? 60 : (p < 80 ? 60 - 3 * (p - 60) : 0)); print t "," v } }' > "$dir/day.csv"
for cmd in $commands; do
  /usr/bin/time -f "%M" -o "$dir/rss" ./target/release/brakeblend "$cmd" --cycle "$dir/day.csv" \
    --record-hz "$hz" --no-figures --out "$dir/$cmd" > /dev/null
  rows=$(find "$dir/$cmd" -name timeseries.csv -exec wc -l {} + | tail -1 | awk '{print $1}')
  echo "$cmd: 24 h cycle at $hz Hz, peak RSS $(( $(cat "$dir/rss") / 1024 )) MiB, $rows time-series rows written"
done
