"""The example scripts run end to end (the quick sweep; the paper's WLTC comparison)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_the_wltc_comparison_example_prints_the_cli_table_and_plots(tmp_path):
    png = tmp_path / "wltc.png"
    p = subprocess.run([sys.executable, EXAMPLES / "wltc_comparison.py", "--out", png],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "| strategy | E_reg (kJ)" in p.stdout and "| nmpc |" in p.stdout
    assert png.stat().st_size > 10_000


def test_the_dask_sweep_example_writes_its_table_and_figure(tmp_path):
    pytest.importorskip("distributed")
    pd = pytest.importorskip("pandas")
    p = subprocess.run([sys.executable, EXAMPLES / "sweep_dask.py", "--quick", "--run", "stop",
                        "--out", tmp_path], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    df = pd.read_parquet(tmp_path / "sweep.parquet")
    assert len(df) == 16 and {"body.mass_kg", "motor.regen_peak_torque_nm", "road", "strategy",
                              "recovery_rate", "wall_s"} <= set(df.columns)
    assert (tmp_path / "eta_reg_vs_mass.png").stat().st_size > 10_000
    stats = json.loads((tmp_path / "throughput.json").read_text())
    assert stats["runs"] == 16 and stats["throughput_runs_per_s"] > 0
