#!/usr/bin/env bash
# Fuzzes the parsers for a bounded time (issue 5): scripts/fuzz.sh [SECONDS] [TARGET...]
#
#   SECONDS  time per target (default 60)
#   TARGET   any of cycle_csv vehicle_toml loss_map_csv problem_json fault_toml cli_args (default: all)
#
# Works on the stable toolchain: cargo-fuzz passes nightly-only rustc flags (-Zsanitizer=...),
# which RUSTC_BOOTSTRAP=1 lets stable rustc accept. The exact command per target is
#
#   RUSTC_BOOTSTRAP=1 cargo fuzz run -s address TARGET fuzz/corpus/TARGET fuzz/seeds/TARGET \
#       -- -max_total_time=SECONDS -timeout=30 -rss_limit_mb=2048
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`) and a C++ compiler (libFuzzer is built from
# source). FUZZ_SANITIZER=none skips AddressSanitizer (faster, still catches every panic).
# fuzz/seeds/TARGET holds the committed seed inputs; fuzz/corpus/TARGET (ignored by git) grows
# as the fuzzer finds new coverage. A crash leaves its input in fuzz/artifacts/TARGET/; the
# script runs every target, then exits 1 if any crashed (2 on a usage or setup error).
set -euo pipefail
cd "$(dirname "$0")/.."

all=(cycle_csv vehicle_toml loss_map_csv problem_json fault_toml cli_args)
secs=${1:-60}
if ! [[ $secs =~ ^[0-9]+$ ]] || [[ $secs -eq 0 ]]; then
    echo "usage: $0 [SECONDS] [TARGET...]; SECONDS must be a whole number > 0" >&2
    exit 2
fi
shift $(($# > 0 ? 1 : 0))
targets=("$@")
[[ ${#targets[@]} -eq 0 ]] && targets=("${all[@]}")
for t in "${targets[@]}"; do
    if [[ ! " ${all[*]} " == *" $t "* ]]; then
        echo "unknown target \`$t\`; known: ${all[*]}" >&2
        exit 2
    fi
done
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "cargo-fuzz is missing: cargo install cargo-fuzz" >&2
    exit 2
fi

export RUSTC_BOOTSTRAP=1
sanitizer=${FUZZ_SANITIZER:-address}
if ! cargo fuzz build -s "$sanitizer"; then
    echo "the fuzz targets do not build" >&2
    exit 2
fi
failed=()
for t in "${targets[@]}"; do
    mkdir -p "fuzz/corpus/$t"
    echo "== $t: ${secs} s"
    if ! cargo fuzz run -s "$sanitizer" "$t" "fuzz/corpus/$t" "fuzz/seeds/$t" -- \
        -max_total_time="$secs" -timeout=30 -rss_limit_mb=2048 -print_final_stats=1; then
        failed+=("$t")
        echo "== $t: CRASH (input in fuzz/artifacts/$t/)" >&2
    fi
done
if [[ ${#failed[@]} -gt 0 ]]; then
    echo "crashed: ${failed[*]}" >&2
    exit 1
fi
echo "no crash in: ${targets[*]}"
