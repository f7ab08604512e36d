"""A parameter sweep on a local Dask cluster: mass × motor peak torque × road × strategy on
WLTC 3b (the default: 5 × 3 × 2 × 4 = 120 runs), on 2 worker processes bound to 127.0.0.1.
Writes one Parquet table (a row per run: its inputs and every summary number) and a figure of
η_reg against mass per strategy, and prints the measured throughput (docs/scaling.md).

    python python/examples/sweep_dask.py [--out runs/sweep] [--workers 2] [--run wltc3b|stop]
                                          [--quick]

The motor's peak torque is set for driving and regeneration alike (`motor.peak_torque_nm` and
`motor.regen_peak_torque_nm`). `--quick` runs a 2 × 2 × 2 × 2 grid for a smoke test.
"""

import argparse
import json
import os
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/sweep", help="output folder")
    ap.add_argument("--workers", type=int, default=2, help="Dask worker processes")
    ap.add_argument("--run", default="wltc3b", help="an embedded cycle or 'stop' (the SPEC §7 hard stop)")
    ap.add_argument("--quick", action="store_true", help="a 16-run grid instead of 120")
    ap.add_argument("--batch", type=int, default=1, help="runs per Dask task")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="connect to a running Dask scheduler (e.g. tcp://HEAD:8786) instead of "
                         "starting a LocalCluster on 127.0.0.1 (docs/scaling.md)")
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    from distributed import Client, LocalCluster

    from brakeblend import sweep

    masses = [1500.0, 1900.0] if args.quick else [1300.0, 1500.0, 1700.0, 1900.0, 2100.0]
    torques = [60.0, 300.0] if args.quick else [60.0, 100.0, 300.0]
    roads = ["dry", "wet"]
    strategies = ["parallel", "series"] if args.quick else ["friction", "parallel", "series", "nmpc"]
    cases = []
    for c in sweep.grid(run=[args.run], strategy=strategies, road=roads,
                        **{"body.mass_kg": masses, "motor.regen_peak_torque_nm": torques}):
        c["vehicle"]["motor.peak_torque_nm"] = c["vehicle"]["motor.regen_peak_torque_nm"]
        cases.append(c)
    os.makedirs(args.out, exist_ok=True)
    t_start = time.perf_counter()
    if args.scheduler:
        client = Client(args.scheduler)
        cluster = None
        workers = sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
    else:
        cluster = LocalCluster(host="127.0.0.1", n_workers=args.workers, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
        workers = args.workers
    print(f"{len(cases)} runs of {args.run} on {workers} Dask workers "
          f"({args.scheduler or '127.0.0.1'}), {args.batch} per task")
    try:
        t_ready = time.perf_counter()
        rows = sweep.run_dask(cases, client, progress=True, batch=args.batch)
        t_done = time.perf_counter()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    df = pd.DataFrame(rows)
    table = os.path.join(args.out, "sweep.parquet")
    df.to_parquet(table, index=False)

    fig, axes = plt.subplots(1, len(roads), figsize=(6 * len(roads), 4.5), sharey=True)
    for ax, road in zip(axes, roads):
        for strategy, color in zip(strategies, ["#777777", "#1f77b4", "#2ca02c", "#d62728"]):
            for torque, style in zip(torques, ["-", "--", ":"]):
                d = df[(df.road == road) & (df.strategy == strategy)
                       & (df["motor.regen_peak_torque_nm"] == torque)].sort_values("body.mass_kg")
                ax.plot(d["body.mass_kg"], 100 * d["recovery_rate"], style, marker="o", color=color,
                        label=f"{strategy}, {torque:.0f} N·m")
        ax.set_title(f"{args.run}, {road} road")
        ax.set_xlabel("mass (kg)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("η_reg (%)")
    axes[-1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    figure = os.path.join(args.out, "eta_reg_vs_mass.png")
    fig.savefig(figure, dpi=100)

    wall = t_done - t_ready
    per_run = df["wall_s"]
    stats = {
        "runs": len(df),
        "workers": workers,
        "batch": args.batch,
        "run": args.run,
        "cluster_start_s": round(t_ready - t_start, 2),
        "sweep_wall_s": round(wall, 2),
        "throughput_runs_per_s": round(len(df) / wall, 3),
        "per_run_s_mean": round(per_run.mean(), 3),
        "per_run_s_by_strategy": {k: round(v, 3) for k, v in per_run.groupby(df.strategy).mean().items()},
        "worker_busy_fraction": round(per_run.sum() / (wall * workers), 3),
        "worker_peak_rss_mb": round(df["worker_rss_mb"].max(), 1),
    }
    stats["parquet_bytes_per_row"] = round(os.path.getsize(table) / len(df), 1)
    with open(os.path.join(args.out, "throughput.json"), "w") as f:
        json.dump(stats, f, indent=2)
    print(json.dumps(stats, indent=2))
    print(f"wrote {table} ({len(df)} rows × {len(df.columns)} columns), {figure}")


if __name__ == "__main__":
    main()
