"""Shared fixtures: the CLI binary (for comparisons with the Rust program) and small inputs."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Path of the release `brakeblend` binary, built with cargo if it is missing or stale
    (cargo decides; a no-op when `cargo test --release` just built it)."""
    exe = os.environ.get("BRAKEBLEND_CLI")
    if exe:
        return Path(exe)
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--bin", "brakeblend"],
        cwd=REPO,
        check=True,
    )
    return REPO / "target" / "release" / "brakeblend"


def run_cli(cli, *args, cwd=None):
    """Runs the CLI, returns the CompletedProcess (text); fails the test on a non-zero exit."""
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert p.returncode == 0, f"brakeblend {' '.join(map(str, args))}: {p.stderr}"
    return p


def comparable(summary):
    """A summary without what legitimately differs between two runs of the same inputs: the
    wall-clock `timing` section and the command line in the provenance."""
    s = dict(summary)
    s.pop("timing", None)
    prov = dict(s["provenance"])
    inputs = dict(prov["inputs"])
    inputs.pop("command_line", None)
    prov["inputs"] = inputs
    s["provenance"] = prov
    return s
