#!/usr/bin/env bash
# Issue 12: what the plant step decides. Runs `series` on WLTC 3b and the hard stop from
# 100 km/h at z = 0.8 (dry and wet, ABS active on wet) with the fixed plant steps 0.1, 1, 2, 5
# and 10 ms and with the adaptive step (--plant-step-tol 1e-4 on the 1 ms grid; recording off),
# and prints each run's wall time, plant steps, energies and stopping distance relative to the
# 0.1 ms run: the accuracy a larger step has to keep (stopping distances within 0.1 %, WLTC
# energies within 0.1 %). The ABS-cycled ice stop is also run from 20 initial speeds
# 99.995 to 100.0045 km/h (0.0005 km/h apart) at 0.1 ms, 1 ms and adaptive: how far one run's
# distance moves with its starting point (the stop's own conditioning) against how far the
# step moves their mean (with its standard error).
#
#   scripts/plant_step.sh [STRATEGY]
set -euo pipefail
cd "$(dirname "$0")/.."
strategy=${1:-series}
cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/brakeblend"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
steps="0.0001 0.001 0.002 0.005 0.01 adaptive"
for dt in $steps; do
  if [ "$dt" = adaptive ]; then step=(--plant-dt 0.001 --plant-step-tol 1e-4); else step=(--plant-dt "$dt"); fi
  s=$(date +%s.%N)
  $bin run --strategy "$strategy" "${step[@]}" --record-hz 0.001 --no-figures --out "$dir/wltc-$dt" > /dev/null
  e=$(date +%s.%N)
  python3 -c "print($e - $s)" > "$dir/wltc-$dt/wall"
  for road in dry wet ice; do
    $bin stop --strategy "$strategy" --from-kmh 100 --intensity 0.8 --road "$road" "${step[@]}" \
      --record-hz 0.001 --no-figures --out "$dir/stop-$road-$dt" > /dev/null
  done
done
spread=$(python3 -c "print(' '.join(f'{100 + i * 0.0005:.4f}' for i in range(-10, 10) if i))")
for dt in 0.0001 0.001 adaptive; do
  if [ "$dt" = adaptive ]; then step=(--plant-dt 0.001 --plant-step-tol 1e-4); else step=(--plant-dt "$dt"); fi
  for v0 in $spread; do
    $bin stop --strategy "$strategy" --from-kmh "$v0" --intensity 0.8 --road ice "${step[@]}" \
      --record-hz 0.001 --no-figures --out "$dir/ice-$v0-$dt" > /dev/null
  done
done
SPREAD="$spread" python3 - "$dir" $steps <<'PY'
import json, sys
d, steps = sys.argv[1], sys.argv[2:]
load = lambda p: json.load(open(f"{d}/{p}/summary.json"))
ref = load(f"wltc-{steps[0]}")["energy_kj"]
keys = ["regen_battery", "braking_total", "aero", "rolling", "slip", "battery_net"]
name = lambda dt: "adaptive" if dt == "adaptive" else f"{1e3 * float(dt):.1f} ms"
print("WLTC 3b, relative to the 0.1 ms run, %:")
print(f"{'step':>9} {'wall s':>7} {'plant steps':>12} " + " ".join(f"{k:>14}" for k in keys))
for dt in steps:
    run = load(f"wltc-{dt}")
    e = run["energy_kj"]
    wall = float(open(f"{d}/wltc-{dt}/wall").read())
    print(f"{name(dt):>9} {wall:7.2f} {run['timing']['plant_steps']:12d} "
          + " ".join(f"{100 * (e[k] - ref[k]) / ref[k]:+14.4f}" for k in keys))
for road in ("dry", "wet", "ice"):
    r = load(f"stop-{road}-{steps[0]}")["stop"]
    print(f"Hard stop 100 km/h, z = 0.8, {road}: stopping distance {r['stopping_distance_m']:.3f} m at 0.1 ms "
          f"(ABS active {r['abs_active_s']:.3f} s); relative, %:")
    for dt in steps[1:]:
        run = load(f"stop-{road}-{dt}")
        s = run["stop"]
        print(f"  {name(dt):>9}: {100 * (s['stopping_distance_m'] - r['stopping_distance_m']) / r['stopping_distance_m']:+.3f} "
              f"(ABS active {s['abs_active_s']:.3f} s, {run['timing']['plant_steps']} plant steps)")
import os
v0s = os.environ["SPREAD"].split()
def ice(dt):
    return [load(f"stop-ice-{dt}")["stop"]["stopping_distance_m"]] + [
        load(f"ice-{v}-{dt}")["stop"]["stopping_distance_m"] for v in v0s]
def stats(xs):
    m = sum(xs) / len(xs)
    sd = (sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) ** 0.5
    return m, sd
ref = ice(steps[0])
mref, sref = stats(ref)
print(f"Ice stop from {len(ref)} starting speeds {v0s[0]}..{v0s[-1]} km/h, relative to their mean "
      f"at 0.1 ms ({mref:.3f} m), %:")
for dt in (steps[0], "0.001", "adaptive"):
    xs = ice(dt)
    m, sd = stats(xs)
    # The reference row has no difference to give a standard error of.
    se = "" if dt == steps[0] else (
        f" (standard error of the difference {100 * (sd ** 2 / len(xs) + sref ** 2 / len(ref)) ** 0.5 / mref:.3f})")
    print(f"  {name(dt):>9}: mean {100 * (m - mref) / mref:+.3f}{se}, one run's standard deviation "
          f"{100 * sd / mref:.3f}, runs from {100 * (min(xs) - mref) / mref:+.3f} to "
          f"{100 * (max(xs) - mref) / mref:+.3f}")
PY
