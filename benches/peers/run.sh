#!/usr/bin/env bash
# Peer benchmarks (benches/peers/README.md): builds brakeblend, installs FASTSim 3 and CasADi
# from PyPI into benches/peers/.venv, and runs both comparisons.
#
#   benches/peers/run.sh [fastsim|casadi|all] [ARGS...]   e.g. `benches/peers/run.sh casadi --horizons 10`
#
# Needs python3 (3.11+, for tomllib) with venv and pip, gcc (IPOPT's compiled-C build) and GNU
# time (/usr/bin/time, Debian package `time`) for the peak RSS. Not part of the test suite.
set -euo pipefail
cd "$(dirname "$0")/../.."
what=${1:-all}
[ $# -gt 0 ] && shift
cargo build --release --quiet
venv=benches/peers/.venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r benches/peers/requirements.txt
case "$what" in
  fastsim) "$venv/bin/python" benches/peers/fastsim_wltc.py "$@" ;;
  casadi) "$venv/bin/python" benches/peers/casadi_nmpc.py "$@" ;;
  all)
    "$venv/bin/python" benches/peers/fastsim_wltc.py "$@"
    echo
    "$venv/bin/python" benches/peers/casadi_nmpc.py "$@"
    ;;
  *) echo "usage: $0 [fastsim|casadi|all] [ARGS...]" >&2; exit 2 ;;
esac
