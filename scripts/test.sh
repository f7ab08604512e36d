#!/usr/bin/env bash
# The one test command: the Rust tests, then the Python package's (README "Tests").
#
#   scripts/test.sh
#
# 1. cargo test --release --lib --bins --tests, then --doc (the library, the CLI, every
#    integration test, the doc-tests; the examples are type-checked and linted by
#    `cargo clippy --all-targets` in .ci/run, not built again here);
# 2. a virtual environment at python/.venv (created on first use, reused after), with the
#    pinned test requirements (python/requirements-test.txt: maturin, pytest, numpy, pandas,
#    pyarrow, polars, dask/distributed, matplotlib, tqdm) from the package index;
# 3. the abi3 wheel built by maturin (python/dist/) and installed into the venv;
# 4. pytest python/tests (which also runs the release CLI built by step 1 to compare with it);
# 5. scripts/test_fmu.sh: both FMUs built and validated with FMPy and fmutool in fmu/.venv,
#    the co-simulated closed loop against the native one (docs/fmu.md).
#
# PYTHON picks the interpreter for a new venv (default: python3, >= 3.9). Exits non-zero on
# the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --release --lib --bins --tests
cargo test --release --doc

VENV=python/.venv
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 9) else "brakeblend needs Python >= 3.9")'
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r python/requirements-test.txt

rm -rf python/dist
"$VENV/bin/maturin" build --release --quiet --manifest-path python/Cargo.toml --out python/dist \
    --interpreter "$VENV/bin/python"
wheels=(python/dist/brakeblend-*-abi3-*.whl)
if [ "${#wheels[@]}" -ne 1 ] || [ ! -f "${wheels[0]}" ]; then
    echo "scripts/test.sh: expected one abi3 wheel in python/dist, found: ${wheels[*]}" >&2
    exit 1
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "${wheels[0]}"

# Run from python/tests' parent so that `import brakeblend` is the installed wheel, not the
# source folder (python/brakeblend has no compiled module).
BRAKEBLEND_CLI="$PWD/target/release/brakeblend" "$VENV/bin/python" -m pytest -q -p no:cacheprovider \
    --rootdir python python/tests

# cargo test --release above built target/release/brakeblend, which the FMU tests compare with.
BRAKEBLEND_CLI_BUILT=1 scripts/test_fmu.sh
