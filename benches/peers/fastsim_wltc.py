#!/usr/bin/env python3
"""brakeblend against NREL FASTSim 3 on WLTC class 3b with FASTSim's 2020 Chevrolet Bolt EV.

Times, in one run and alternating so both see the same machine load:
  * FASTSim: `SimDrive(veh, cyc).run()` in this process (what a FASTSim user times), and the
    whole process (`python -c` that imports fastsim, loads the car and runs);
  * brakeblend: the whole process `brakeblend run` (summary.json and the full 100 Hz
    timeseries.csv, figures off) with `series` and with `nmpc`, and its peak RSS.
Prints the medians of --runs runs, the ratios against the issue's targets, and the energy
agreement at the wheels (aero, rolling, braking) with each difference explained by the same
integral done both ways on the cycle trace (below).

Usage: benches/peers/fastsim_wltc.py [--runs 5] [--brakeblend target/release/brakeblend]
(benches/peers/run.sh builds brakeblend and sets up the virtual environment first.)
"""

import argparse
import atexit
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import fastsim as fsim

ROOT = Path(__file__).resolve().parents[2]
G_BRAKEBLEND = 9.81  # m/s², brakeblend's `units::G`
BOLT = "2020 Chevrolet Bolt EV thrml.yaml"
ADAPTIVE_TOL = "1e-4"  # m/s, the adaptive plant step's tolerance (docs/performance.md)


def wltc3b():
    rows = list(csv.DictReader(open(ROOT / "data/cycles/wltc3b.csv")))
    t = np.array([float(r["time_s"]) for r in rows])
    v = np.array([float(r["speed_kmh"]) for r in rows]) / 3.6
    return t, v


def fastsim_run(t, v):
    """One FASTSim run; returns (seconds spent in construction + run, the flattened result)."""
    veh = fsim.Vehicle.from_resource(BOLT)
    veh.set_save_interval(1)
    cyc = fsim.Cycle.from_dict({"time_seconds": list(t), "speed_meters_per_second": list(v)})
    t0 = time.perf_counter()
    sd = fsim.SimDrive(veh, cyc)
    sd.run()
    return time.perf_counter() - t0, sd


FASTSIM_PROCESS = f"""
import csv, fastsim as fsim
rows = list(csv.DictReader(open({str(ROOT / 'data/cycles/wltc3b.csv')!r})))
cyc = fsim.Cycle.from_dict({{"time_seconds": [float(r["time_s"]) for r in rows],
    "speed_meters_per_second": [float(r["speed_kmh"]) / 3.6 for r in rows]}})
veh = fsim.Vehicle.from_resource({BOLT!r}); veh.set_save_interval(1)
fsim.SimDrive(veh, cyc).run()
"""


GNU_TIME = "/usr/bin/time"


def timed_process(argv):
    """Wall seconds and peak RSS (MiB, None without GNU time) of one child process. The peak
    comes from GNU time (Debian package `time`): a child of this Python process, forked or
    vforked, has the parent's resident pages counted in its own ru_maxrss at exec."""
    with tempfile.NamedTemporaryFile() as rss, tempfile.TemporaryFile() as err:
        wrapped = [GNU_TIME, "-f", "%M", "-o", rss.name, *argv] if os.path.exists(GNU_TIME) else argv
        t0 = time.perf_counter()
        p = subprocess.run(wrapped, stdout=subprocess.DEVNULL, stderr=err)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            err.seek(0)
            sys.exit(f"{' '.join(map(str, argv))} failed:\n{err.read().decode()}")
        text = Path(rss.name).read_text().strip()
    return wall, (int(text.splitlines()[-1]) / 1024.0 if text else None)


def bolt_vehicle_toml(veh_dict, rho):
    """brakeblend's vehicle file for FASTSim's Bolt: the chassis and mass mapped key by key;
    the powertrain keeps brakeblend's defaults (FASTSim's efficiency curves are not a loss
    map), so only the wheel-side energies are compared."""
    ch = veh_dict["chassis"]
    wheelbase = ch["wheel_base_meters"]
    # FASTSim's drive_axle_weight_frac is the static share on the (front) drive axle:
    # F_z1/(m g) = b/l, so a = l (1 − frac).
    a = wheelbase * (1.0 - ch["drive_axle_weight_frac"])
    mapping = {
        "body.mass_kg": veh_dict["mass_kilograms"],
        "body.wheelbase_m": wheelbase,
        "body.cg_to_front_axle_m": a,
        "body.cg_height_m": ch["cg_height_meters"],
        "body.drag_coefficient": ch["drag_coef"],
        "body.frontal_area_m2": ch["frontal_area_square_meters"],
        "body.air_density_kgpm3": rho,
        "body.rolling_resistance": ch["wheel_rr_coef"],
        # FASTSim: num_wheels = 4 wheels of this inertia each; brakeblend: 2 per axle.
        "wheels.wheel_inertia_kgm2": ch["wheel_inertia_kilogram_square_meters"],
        "wheels.tire_radius_m": ch["wheel_radius_meters"],
        # FASTSim has no rotor inertia.
        "driveline.rotor_inertia_kgm2": 0.0,
    }
    assert ch["num_wheels"] == 4 and ch["drive_type"] == "FWD", ch
    sections = {}
    for key, value in mapping.items():
        sec, name = key.split(".")
        sections.setdefault(sec, []).append(f"{name} = {value!r}")
    text = "# FASTSim 3 '2020 Chevrolet Bolt EV' chassis, written by benches/peers/fastsim_wltc.py\n"
    for sec, lines in sections.items():
        text += f"\n[{sec}]\n" + "\n".join(lines) + "\n"
    return text, mapping


def trace_integrals(t, v, m_eff, cd_a_rho, f_rr_force, fine_hz=1000):
    """The wheel energies of the cycle trace (kJ), both ways:
    FASTSim's 1 s steps (average speed v̄ per step: P_drag = ½ρC_dA v̄³, the step's braking
    when its net tractive power is negative) and brakeblend's continuous form (the linear
    speed ramp between the 1 Hz points integrated at `fine_hz`: ∫½ρC_dA v³ dt, braking
    ∫max(0, −P_tractive) dt). `f_rr_force` is (FASTSim's, brakeblend's) rolling force, N."""
    dt = np.diff(t)
    v0, v1 = v[:-1], v[1:]
    vbar = 0.5 * (v0 + v1)
    acc = (v1 - v0) / dt
    p_drag = 0.5 * cd_a_rho * vbar**3
    p_rr = f_rr_force[0] * vbar
    p_tr = m_eff * acc * vbar + p_drag + p_rr
    coarse = {
        "aero": (p_drag * dt).sum() / 1e3,
        "rolling": (p_rr * dt).sum() / 1e3,
        "braking": -(np.minimum(p_tr, 0) * dt).sum() / 1e3,
    }
    n = int(round((t[-1] - t[0]) * fine_hz))
    tf = t[0] + (np.arange(n) + 0.5) / fine_hz
    vf = np.interp(tf, t, v)
    af = acc[np.minimum(np.searchsorted(t, tf, side="right") - 1, len(acc) - 1)]  # the ramp slope
    pf_drag = 0.5 * cd_a_rho * vf**3
    pf_rr = f_rr_force[1] * vf
    pf_tr = m_eff * af * vf + pf_drag + pf_rr
    h = 1.0 / fine_hz
    fine = {
        "aero": pf_drag.sum() * h / 1e3,
        "rolling": pf_rr.sum() * h / 1e3,
        "braking": -np.minimum(pf_tr, 0).sum() * h / 1e3,
    }
    return coarse, fine


def peak_text(peaks):
    if any(p is None for p in peaks):
        return "peak RSS not measured (no GNU time)"
    mb = max(peaks) * 1.048576
    return f"peak RSS {mb:.1f} MB ({'meets' if mb <= 50 else 'misses'} <= 50 MB)"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--brakeblend", default=str(ROOT / "target/release/brakeblend"))
    args = ap.parse_args()
    if args.runs < 5:
        sys.exit("--runs: at least 5 (medians of 5 or more runs)")
    t, v = wltc3b()

    # One FASTSim run for the result and the air density its drag power uses.
    _, sd = fastsim_run(t, v)
    d = sd.to_dict(flatten=True)
    veh = fsim.Vehicle.from_resource(BOLT).to_dict()
    ch = veh["chassis"]
    hist = lambda k: np.array(d["veh.history." + k])
    p_drag = hist("pwr_drag_watts")
    v_ach = hist("speed_ach_meters_per_second")
    vbar = 0.5 * (v_ach[1:] + v_ach[:-1])
    moving = vbar > 1.0
    rho_drag = 2 * p_drag[1:][moving] / (ch["drag_coef"] * ch["frontal_area_square_meters"] * vbar[moving] ** 3)
    rho_hist = hist("air_density_kilograms_per_cubic_meter")[1:]
    rho = float(np.median(rho_drag))
    print("FASTSim 3.1 Bolt EV on WLTC 3b: air density")
    print(f"  history output air_density: {np.median(rho_hist):.6f} kg/m³")
    print(
        f"  implied by pwr_drag = ½ρC_dA v̄³: {rho:.6f} kg/m³ "
        f"(spread {rho_drag.min():.6f}..{rho_drag.max():.6f}); brakeblend is given this one"
    )

    toml_text, mapping = bolt_vehicle_toml(veh, rho)
    work = Path(tempfile.mkdtemp(prefix="peers-"))
    atexit.register(shutil.rmtree, work, ignore_errors=True)
    (work / "bolt_ev.toml").write_text(toml_text)
    print("\nVehicle mapping (FASTSim chassis -> brakeblend vehicle file):")
    for k, val in mapping.items():
        print(f"  {k:32s} {val:.6g}")

    # Timings, alternating so both see the same load.
    # (label, strategy, extra arguments): the default fixed 1 ms step and the adaptive step.
    variants = [
        ("series", "series", []),
        ("series, adaptive step", "series", ["--plant-step-tol", ADAPTIVE_TOL]),
        ("nmpc", "nmpc", []),
        ("nmpc, adaptive step", "nmpc", ["--plant-step-tol", ADAPTIVE_TOL]),
    ]
    fs_inproc, fs_proc = [], []
    bb = {label: [] for label, _, _ in variants}
    rss = {label: [] for label, _, _ in variants}
    for i in range(args.runs):
        fs_inproc.append(fastsim_run(t, v)[0])
        fs_proc.append(timed_process([sys.executable, "-c", FASTSIM_PROCESS])[0])
        for k, (label, strat, extra) in enumerate(variants):
            out = work / f"{k}-{i}"
            wall, peak = timed_process(
                [args.brakeblend, "run", "--vehicle", str(work / "bolt_ev.toml"), "--strategy", strat,
                 "--cycle", "wltc3b", "--no-figures", "--out", str(out), *extra]
            )
            bb[label].append(wall)
            rss[label].append(peak)
    med = statistics.median
    f_in, f_pr = med(fs_inproc), med(fs_proc)
    print(f"\nTimes, median of {args.runs} runs (this machine, this load; read the ratios):")
    print(f"  FASTSim SimDrive construction + run, in process   {1e3 * f_in:9.1f} ms")
    print(f"  FASTSim whole process (python, import, load, run)  {1e3 * f_pr:9.1f} ms")
    print(f"  brakeblend run (whole process, summary + 100 Hz CSV; adaptive: --plant-step-tol {ADAPTIVE_TOL}):")
    for label, strat, _ in variants:
        ts = bb[label]
        target = 3.0 if strat == "series" else 5.0
        r = med(ts) / f_in
        ok = "meets" if r <= target else "misses"
        print(
            f"    {label:22s} {1e3 * med(ts):7.1f} ms = {r:5.2f}x FASTSim's run ({ok} <= {target:.0f}x); "
            f"{med(ts) / f_pr:4.2f}x its whole process; {peak_text(rss[label])}"
        )

    # Energy agreement at the wheels.
    s = json.load(open(work / "0-0" / "summary.json"))
    s_adaptive = json.load(open(work / "1-0" / "summary.json"))
    e = s["energy_kj"]
    fs = {
        "aero": float(d["veh.state.energy_drag_joules"]) / 1e3,
        "rolling": float(d["veh.state.energy_rr_joules"]) / 1e3,
        "braking": -(np.minimum(hist("pwr_tractive_watts"), 0) * np.r_[0, np.diff(hist("time_seconds"))]).sum() / 1e3,
    }
    m = mapping["body.mass_kg"]
    m_eff = m + 4 * mapping["wheels.wheel_inertia_kgm2"] / mapping["wheels.tire_radius_m"] ** 2
    cd_a_rho = ch["drag_coef"] * ch["frontal_area_square_meters"] * rho
    # FASTSim's g, from its rolling work over its distance (its history has no g).
    g_fs = fs["rolling"] * 1e3 / (ch["wheel_rr_coef"] * m * float(hist("dist_meters")[-1]))
    print(f"\nFASTSim's g implied by energy_rr = f_r m g x: {g_fs:.5f} m/s² (brakeblend: {G_BRAKEBLEND})")
    rr = (ch["wheel_rr_coef"] * m * g_fs, ch["wheel_rr_coef"] * m * G_BRAKEBLEND)
    coarse, fine = trace_integrals(t, v, m_eff, cd_a_rho, rr)
    ours = {
        "aero": e["aero"],
        "rolling": e["rolling"],
        "braking": e["cycle_braking_demand"],
    }
    print("\nEnergy at the wheels on WLTC 3b, kJ (brakeblend `series`, FASTSim, and the trace")
    print("integrated both ways in this script: FASTSim's 1 s average-speed steps with its g, and")
    print("the linear speed ramp at 1 kHz that brakeblend's plant follows, with brakeblend's g):")
    print(f"  {'term':8s} {'brakeblend':>11s} {'FASTSim':>10s} {'diff':>8s} | {'trace 1 s':>10s} {'trace 1 kHz':>11s} {'diff':>8s}")
    for k in ("aero", "rolling", "braking"):
        dif = 100 * (ours[k] - fs[k]) / fs[k]
        dtr = 100 * (fine[k] - coarse[k]) / coarse[k]
        print(f"  {k:8s} {ours[k]:11.1f} {fs[k]:10.1f} {dif:+7.2f}% | {coarse[k]:10.1f} {fine[k]:11.1f} {dtr:+7.2f}%")
    ea = s_adaptive["energy_kj"]
    print("  with the adaptive step: " + ", ".join(
        f"{k} {ea[key]:.1f} ({100 * (ea[key] - e[key]) / e[key]:+.3f} % from the fixed step)"
        for k, key in (("aero", "aero"), ("rolling", "rolling"), ("braking", "cycle_braking_demand"),
                       ("E_reg", "regen_battery"), ("E_brk", "braking_total"))))
    print(f"  brakeblend's braking delivered at the wheels (E_brk): {e['braking_total']:.1f} kJ; "
          f"its tracking: speed RMSE {s['speed_rmse_kmh']:.4f} km/h")
    print("  A difference the trace's two integrals reproduce is the discretisation (FASTSim's 1 s")
    print("  step against the continuous ramp) and g; what is left is the models' (brakeblend's")
    print("  driver tracking the trace, its tyre slip, its axle loads).")
    for k in ("aero", "rolling", "braking"):
        left = 100 * (ours[k] - fs[k]) / fs[k] - 100 * (fine[k] - coarse[k]) / coarse[k]
        print(f"  {k:8s} left after the discretisation: {left:+.2f}%")


if __name__ == "__main__":
    main()
