#!/usr/bin/env bash
# Builds the two FMI 2.0 co-simulation FMUs of brakeblend (docs/fmu.md) into target/fmu/:
#   brakeblend_controller.fmu  the brake ECU with its blending strategies
#   brakeblend_plant.fmu       the car, its demand source and its energy terms
# Both hold the same cdylib (fmu/, release), renamed to binaries/linux64/<modelIdentifier>.so,
# with modelDescription.xml and documentation/index.html written from the variable tables
# (target/release/fmu-describe). Linux x86_64 only: other platforms in docs/fmu.md.
set -euo pipefail
cd "$(dirname "$0")/.."
case "$(uname -s)-$(uname -m)" in
  Linux-x86_64) platform=linux64 ;;
  *) echo "build_fmus.sh: this script packs Linux x86_64 binaries only (docs/fmu.md: other platforms)" >&2; exit 2 ;;
esac
cargo build --release -p brakeblend-fmu --lib --bins
target_dir="${CARGO_TARGET_DIR:-target}"
lib="$target_dir/release/libbrakeblend_fmu.so"
out="$target_dir/fmu"
stage="$out/stage"
rm -rf "$stage"
mkdir -p "$stage"
"$target_dir/release/fmu-describe" --out "$stage" >/dev/null
for id in brakeblend_controller brakeblend_plant; do
  mkdir -p "$stage/$id/binaries/$platform"
  # Without the release profile's line tables (debug info the FMU does not need).
  objcopy --strip-debug "$lib" "$stage/$id/binaries/$platform/$id.so"
  # The zip is written next to its final name and renamed: a reader never sees half a file.
  python3 - "$stage/$id" "$out/$id.fmu" <<'PY'
import os, sys, zipfile
src, dst = sys.argv[1], sys.argv[2]
tmp = dst + ".tmp"
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    for root, _, files in os.walk(src):
        for f in sorted(files):
            path = os.path.join(root, f)
            z.write(path, os.path.relpath(path, src))
os.replace(tmp, dst)
PY
  echo "built $out/$id.fmu"
done
rm -rf "$stage"
