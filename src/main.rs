//! `brakeblend`: the command-line front end. A thin layer over the library: parse flags,
//! call `brakeblend::sim`, write outputs with `brakeblend::report`.

use brakeblend::config::{Road, VehicleConfig, DEFAULT_VEHICLE_TOML};
use brakeblend::cycle::{Cycle, EMBEDDED};
use brakeblend::error::{Error, Result};
use brakeblend::metrics::Summary;
use brakeblend::plant::Plant;
use brakeblend::report;
use brakeblend::sim::{run_cycle, run_stop, RunOutput, SimSettings, StopSpec};
use brakeblend::strategy::{Strategy, StrategyKind};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// A run whose energy balance residual exceeds this fails (SPEC §6).
const ENERGY_BALANCE_TOLERANCE: f64 = 0.01;

#[derive(Parser)]
#[command(
    name = "brakeblend",
    version,
    about = "Cooperative regenerative braking of a FWD electric car: closed-loop simulation, blending strategies and metrics"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one strategy on a drive cycle; writes DIR/summary.json and DIR/timeseries.csv.
    Run(RunArgs),
    /// Run several strategies on the same scenario and print a comparison table
    /// (no arguments: the paper's WLTC test, WLTC 3b, SOC 0.80, dry, into ./runs/).
    Compare(CompareArgs),
    /// Hard stop: steady at --from-kmh, then the demand ramps to z·m·g·R_t until standstill.
    Stop(StopArgs),
    /// List the embedded drive cycles.
    Cycles,
    /// Vehicle parameters.
    Vehicle(VehicleArgs),
    /// Time whole WLTC 3b runs (median of repeated runs, release build recommended).
    Bench(BenchArgs),
}

#[derive(Args, Clone)]
struct CommonArgs {
    /// Vehicle TOML file (a partial file overrides the defaults; see `vehicle --print-default`).
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Road surface preset.
    #[arg(long, value_enum, default_value_t = Road::Dry)]
    road: Road,
    /// Initial state of charge, fraction.
    #[arg(long, default_value_t = 0.8)]
    soc0: f64,
    /// Plant integration step, s.
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    plant_dt: f64,
    /// Time-series recording rate, Hz.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    record_hz: f64,
    /// Overwrite results already in the output folder.
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct RunArgs {
    /// Embedded cycle name (see `cycles`) or a CSV file.
    #[arg(long, default_value = "wltc3b")]
    cycle: String,
    /// Blending strategy.
    #[arg(long, value_enum, default_value_t = StrategyKind::Series)]
    strategy: StrategyKind,
    /// Output folder [default: runs/<strategy>-<cycle>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args)]
struct CompareArgs {
    /// Embedded cycle name or a CSV file.
    #[arg(long, default_value = "wltc3b")]
    cycle: String,
    /// Comma-separated strategies.
    #[arg(long, value_delimiter = ',', default_value = "friction,parallel,series")]
    strategies: Vec<StrategyKind>,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    out: PathBuf,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args)]
struct StopArgs {
    /// Start speed, km/h.
    #[arg(long, default_value_t = 100.0)]
    from_kmh: f64,
    /// Braking intensity z (demand z·m·g·R_t).
    #[arg(long, default_value_t = 0.8)]
    intensity: f64,
    /// Ramp time of the demand, s.
    #[arg(long, default_value_t = 0.3)]
    ramp_s: f64,
    /// Blending strategy.
    #[arg(long, value_enum, default_value_t = StrategyKind::Series)]
    strategy: StrategyKind,
    /// Output folder [default: runs/stop-<strategy>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args)]
struct VehicleArgs {
    /// Print the default vehicle TOML, every field commented.
    #[arg(long)]
    print_default: bool,
    /// Load, validate and print this vehicle file (all values, defaults filled in).
    #[arg(long, value_name = "FILE")]
    check: Option<PathBuf>,
}

#[derive(Args)]
struct BenchArgs {
    /// Strategy to time.
    #[arg(long, value_enum, default_value_t = StrategyKind::Series)]
    strategy: StrategyKind,
    /// Number of timed runs.
    #[arg(long, default_value_t = 5)]
    runs: usize,
}

fn load_vehicle(path: &Option<PathBuf>) -> Result<VehicleConfig> {
    match path {
        Some(p) => VehicleConfig::from_file(p),
        None => Ok(VehicleConfig::default()),
    }
}

fn settings(c: &CommonArgs) -> Result<SimSettings> {
    if !(c.record_hz.is_finite() && c.record_hz > 0.0) {
        return Err(Error::Usage(format!("--record-hz {} must be > 0", c.record_hz)));
    }
    let s = SimSettings {
        plant_dt_s: c.plant_dt,
        record_dt_s: 1.0 / c.record_hz,
        soc0: c.soc0,
        road: c.road,
        ..SimSettings::default()
    };
    s.validate()?;
    Ok(s)
}

fn build(kind: StrategyKind, car: &VehicleConfig, road: Road) -> Result<Box<dyn Strategy>> {
    Ok(kind.build(&Plant::new(car, road)?))
}

/// Refuses to overwrite earlier results (`marker` in `dir`) unless `force`.
fn check_out_dir(dir: &Path, marker: &str, force: bool) -> Result<()> {
    if !force && dir.join(marker).exists() {
        return Err(Error::Usage(format!(
            "{} already holds results ({marker}); pass --force to overwrite them or choose another --out",
            dir.display()
        )));
    }
    Ok(())
}

fn finish_run(out: &RunOutput, dir: &Path) -> Result<()> {
    report::write_run(dir, out)?;
    println!("{}", report::human_summary(&out.summary));
    println!("  wrote {}", dir.display());
    out.check_energy_balance(ENERGY_BALANCE_TOLERANCE)
}

fn cmd_run(a: RunArgs) -> Result<()> {
    let car = load_vehicle(&a.common.vehicle)?;
    let cycle = Cycle::load(&a.cycle)?;
    let s = settings(&a.common)?;
    let dir = a
        .out
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-{}", a.strategy, cycle.name())));
    check_out_dir(&dir, "summary.json", a.common.force)?;
    let mut strategy = build(a.strategy, &car, s.road)?;
    let out = run_cycle(&car, &cycle, strategy.as_mut(), &s)?;
    finish_run(&out, &dir)
}

fn cmd_stop(a: StopArgs) -> Result<()> {
    let car = load_vehicle(&a.common.vehicle)?;
    let s = settings(&a.common)?;
    let dir = a
        .out
        .unwrap_or_else(|| PathBuf::from(format!("runs/stop-{}", a.strategy)));
    check_out_dir(&dir, "summary.json", a.common.force)?;
    let spec = StopSpec {
        from_kmh: a.from_kmh,
        intensity: a.intensity,
        ramp_s: a.ramp_s,
        ..StopSpec::default()
    };
    let mut strategy = build(a.strategy, &car, s.road)?;
    let out = run_stop(&car, &spec, strategy.as_mut(), &s)?;
    finish_run(&out, &dir)
}

fn cmd_compare(a: CompareArgs) -> Result<()> {
    if a.strategies.is_empty() {
        return Err(Error::Usage("--strategies needs at least one strategy".into()));
    }
    let car = load_vehicle(&a.common.vehicle)?;
    let cycle = Cycle::load(&a.cycle)?;
    let s = settings(&a.common)?;
    check_out_dir(&a.out, "comparison.json", a.common.force)?;
    let mut summaries: Vec<Summary> = Vec::new();
    let mut broken = Vec::new();
    for kind in &a.strategies {
        eprintln!("running {kind} on {} ...", cycle.name());
        let mut strategy = build(*kind, &car, s.road)?;
        let out = run_cycle(&car, &cycle, strategy.as_mut(), &s)?;
        report::write_run(&a.out.join(kind.name()), &out)?;
        if let Err(e) = out.check_energy_balance(ENERGY_BALANCE_TOLERANCE) {
            broken.push(e.to_string());
        }
        summaries.push(out.summary);
    }
    report::write_comparison(&a.out, &summaries)?;
    println!("{}", report::comparison_markdown(&summaries));
    println!(
        "wrote {}/comparison.json, comparison.md and one folder per strategy",
        a.out.display()
    );
    if !broken.is_empty() {
        return Err(Error::Physics(broken.join("\n")));
    }
    Ok(())
}

fn cmd_cycles() -> Result<()> {
    println!(
        "{:<8} {:>10} {:>13} {:>10} {:>11}",
        "name", "duration_s", "distance_km", "max_kmh", "mean_kmh"
    );
    for name in EMBEDDED {
        let c = Cycle::embedded(name)?.summary();
        println!(
            "{:<8} {:>10.0} {:>13.3} {:>10.1} {:>11.1}",
            c.name, c.duration_s, c.distance_km, c.max_speed_kmh, c.mean_speed_kmh
        );
    }
    Ok(())
}

fn cmd_vehicle(a: VehicleArgs) -> Result<()> {
    if let Some(p) = &a.check {
        let car = VehicleConfig::from_file(p)?;
        print!("{}", toml::to_string(&car).map_err(|e| Error::Usage(e.to_string()))?);
        return Ok(());
    }
    if a.print_default {
        print!("{DEFAULT_VEHICLE_TOML}");
        return Ok(());
    }
    Err(Error::Usage("vehicle: pass --print-default or --check FILE".into()))
}

fn cmd_bench(a: BenchArgs) -> Result<()> {
    if a.runs == 0 {
        return Err(Error::Usage("--runs must be at least 1".into()));
    }
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b")?;
    let s = SimSettings::default();
    let mut times = Vec::with_capacity(a.runs);
    for i in 0..a.runs {
        let mut strategy = build(a.strategy, &car, s.road)?;
        let t = std::time::Instant::now();
        let out = run_cycle(&car, &cycle, strategy.as_mut(), &s)?;
        let el = t.elapsed().as_secs_f64();
        eprintln!("run {}: {:.3} s (eta_reg {:.4})", i + 1, el, out.summary.recovery_rate);
        times.push(el);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "WLTC 3b ({} s simulated, plant 1 ms, recording 100 Hz) with {}: median {:.3} s over {} runs = {:.0}x real time",
        cycle.duration_s(),
        a.strategy,
        median,
        a.runs,
        cycle.duration_s() / median
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => cmd_run(a),
        Command::Compare(a) => cmd_compare(a),
        Command::Stop(a) => cmd_stop(a),
        Command::Cycles => cmd_cycles(),
        Command::Vehicle(a) => cmd_vehicle(a),
        Command::Bench(a) => cmd_bench(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                Error::Physics(_) => ExitCode::from(3),
                _ => ExitCode::from(2),
            }
        }
    }
}
