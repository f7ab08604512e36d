#!/usr/bin/env bash
# Issue 12: what the plant step decides. Runs `series` on WLTC 3b and the hard stop from
# 100 km/h at z = 0.8 (dry and wet, ABS active on wet) with the fixed plant steps 0.1, 1, 2, 5
# and 10 ms (recording off), and prints each run's wall time and its energies and stopping
# distance relative to the 0.1 ms run: the accuracy an adaptive or larger step has to keep
# (stopping distances within 0.1 %, WLTC energies within 0.1 %).
#
#   scripts/plant_step.sh [STRATEGY]
set -euo pipefail
cd "$(dirname "$0")/.."
strategy=${1:-series}
cargo build --release --quiet
bin=target/release/brakeblend
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
steps="0.0001 0.001 0.002 0.005 0.01"
for dt in $steps; do
  s=$(date +%s.%N)
  $bin run --strategy "$strategy" --plant-dt "$dt" --record-hz 0.001 --no-figures --out "$dir/wltc-$dt" > /dev/null
  e=$(date +%s.%N)
  echo "$e - $s" | bc > "$dir/wltc-$dt/wall"
  for road in dry wet; do
    $bin stop --strategy "$strategy" --from-kmh 100 --intensity 0.8 --road "$road" --plant-dt "$dt" \
      --record-hz 0.001 --no-figures --out "$dir/stop-$road-$dt" > /dev/null
  done
done
python3 - "$dir" $steps <<'PY'
import json, sys
d, steps = sys.argv[1], sys.argv[2:]
load = lambda p: json.load(open(f"{d}/{p}/summary.json"))
ref = load(f"wltc-{steps[0]}")["energy_kj"]
keys = ["regen_battery", "braking_total", "aero", "rolling", "slip", "battery_net"]
print("WLTC 3b, relative to the 0.1 ms run, %:")
print(f"{'step':>8} {'wall s':>7} " + " ".join(f"{k:>14}" for k in keys))
for dt in steps:
    e = load(f"wltc-{dt}")["energy_kj"]
    wall = float(open(f"{d}/wltc-{dt}/wall").read())
    print(f"{1e3 * float(dt):6.1f}ms {wall:7.2f} " + " ".join(f"{100 * (e[k] - ref[k]) / ref[k]:+14.4f}" for k in keys))
for road in ("dry", "wet"):
    r = load(f"stop-{road}-{steps[0]}")["stop"]
    print(f"Hard stop 100 km/h, z = 0.8, {road}: stopping distance {r['stopping_distance_m']:.3f} m at 0.1 ms; relative, %:")
    for dt in steps[1:]:
        s = load(f"stop-{road}-{dt}")["stop"]
        print(f"  {1e3 * float(dt):5.1f} ms: {100 * (s['stopping_distance_m'] - r['stopping_distance_m']) / r['stopping_distance_m']:+.3f} "
              f"(ABS active {s.get('abs_active_s', 0):.3f} s)")
PY
