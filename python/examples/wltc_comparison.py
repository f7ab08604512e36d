"""The paper's WLTC comparison (Chu et al. 2021, Table 2) from Python: WLTC class 3b, SOC 0.80,
dry road, the four strategies friction / parallel / series / nmpc on the default car. Prints the
table `brakeblend compare` prints (the same numbers) and plots η_reg, E_reg, Σ|ΔT_m| and the SOC
traces with matplotlib.

    python python/examples/wltc_comparison.py [--out runs/py-wltc.png]
"""

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import brakeblend as bb  # noqa: E402

STRATEGIES = ["friction", "parallel", "series", "nmpc"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/py-wltc-comparison.png", help="figure file (PNG)")
    args = ap.parse_args()

    car = bb.Vehicle.default()
    cycle = bb.Cycle.from_resource("wltc3b")
    t0 = time.perf_counter()
    cmp = bb.compare(car, cycle, strategies=STRATEGIES, road="dry", soc0=0.8, progress=True)
    print(cmp.markdown)
    print(f"({len(STRATEGIES)} runs in {time.perf_counter() - t0:.1f} s)")

    s = {k: r.summary for k, r in cmp.results.items()}
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    colors = ["#777777", "#1f77b4", "#2ca02c", "#d62728"]
    ax[0, 0].bar(STRATEGIES, [100 * s[k]["recovery_rate"] for k in STRATEGIES], color=colors)
    ax[0, 0].set_ylabel("η_reg (%)")
    ax[0, 0].set_title("Braking energy recovered (battery in / wheel braking)")
    ax[0, 1].bar(STRATEGIES, [s[k]["energy_kj"]["regen_battery"] for k in STRATEGIES], color=colors)
    ax[0, 1].set_ylabel("E_reg (kJ)")
    ax[0, 1].set_title("Energy into the battery")
    ax[1, 0].bar(STRATEGIES, [s[k]["torque_variation_nm"] for k in STRATEGIES], color=colors)
    ax[1, 0].set_ylabel("Σ|ΔT_m| (N·m)")
    ax[1, 0].set_title("Motor torque variation")
    for k, c in zip(STRATEGIES, colors):
        ts = cmp.results[k].timeseries
        ax[1, 1].plot(ts["time_s"], ts["soc"], label=k, color=c, lw=1)
    ax[1, 1].set_xlabel("time (s)")
    ax[1, 1].set_ylabel("SOC")
    ax[1, 1].set_title("State of charge")
    ax[1, 1].legend()
    fig.suptitle("WLTC 3b, SOC 0.80, dry road (brakeblend, paper Table 2's test)")
    fig.tight_layout()
    import os

    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
