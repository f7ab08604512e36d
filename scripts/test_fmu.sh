#!/usr/bin/env bash
# Builds brakeblend's FMUs and validates them (docs/fmu.md, "What is tested"):
#   1. scripts/build_fmus.sh: both .fmu files into target/fmu/;
#   2. the native references: fmu-native (the native loop's frames and commands) and the CLI
#      (`brakeblend run` / `brakeblend stop` summary.json), release builds;
#   3. cargo test -p brakeblend-fmu: the variable tables, the XML, the C entry points' guard;
#   4. pytest fmu/tests with FMPy in fmu/.venv (created or reused; pinned by
#      fmu/requirements.lock, reinstalled when that file changes).
# Exits non-zero on any failure. Linux x86_64 only.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
venv=fmu/.venv
lock=fmu/requirements.lock
if [ ! -x "$venv/bin/python" ] || ! cmp -s "$lock" "$venv/requirements.lock"; then
  echo "test_fmu.sh: installing $lock into $venv"
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$lock"
  cp "$lock" "$venv/requirements.lock"
fi
scripts/build_fmus.sh
# scripts/test.sh sets BRAKEBLEND_CLI_BUILT=1: its `cargo test --release` built the CLI, and a
# second build of it alone would resolve the dependencies' features differently and compile
# the library again (about 50 s on 2 cores).
if [ "${BRAKEBLEND_CLI_BUILT:-0}" != 1 ]; then
  cargo build --release -p brakeblend --bin brakeblend
fi
cargo test --release -p brakeblend-fmu
"$venv/bin/python" -m pytest fmu/tests -q -rA -p no:cacheprovider "$@"
echo "test_fmu.sh: all FMU checks passed in $(( $(date +%s) - start )) s"
