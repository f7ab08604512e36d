//! The command-line front end of the `brakeblend` program (behind the `cli` feature). A thin
//! layer over the library: parse flags, call [`crate::sim`] / [`crate::scenario`], write
//! outputs with [`crate::job`], [`crate::report`] and [`crate::figures`].
//!
//! [`main`] is the program; [`check_args`] parses a command line and builds everything the
//! command would run with (vehicle, cycle, settings, stop, strategy specs), validation
//! included, without running it: the entry point of the `cli_args` fuzz target.

use crate::config::{Road, VehicleConfig, DEFAULT_VEHICLE_TOML};
use crate::cycle::{Cycle, EMBEDDED};
use crate::error::{Error, Result};
use crate::figures;
use crate::job::{self, write_one, Job, NmpcOptions, RunOptions, ENERGY_BALANCE_TOLERANCE};
use crate::metrics::Summary;
use crate::optimizer::PredictionScheme;
use crate::output::OutputDir;
use crate::provenance::RunInputs;
use crate::report;
use crate::scenario::{self, Scenario};
use crate::settings::TimeseriesFormat;
use crate::sim::{run_cycle, SimSettings, StopSpec};
use crate::strategy::{StrategyKind, StrategySpec};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Writes a line to stdout; a closed pipe (`brakeblend ... | head`) is not an error.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// Writes text to stdout without a newline, ignoring a closed pipe.
macro_rules! say_raw {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

#[derive(Parser)]
#[command(
    name = "brakeblend",
    version,
    about = "Cooperative regenerative braking of a FWD electric car: closed-loop simulation, blending strategies and metrics",
    after_help = "Exit status: 0 success; 2 bad input or usage (the message names the file, line and field); 3 a physics check failed (the energy audit does not close); 4 some runs of a suite failed (the others were written)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one strategy on a drive cycle (or a named scenario); writes DIR/summary.json,
    /// DIR/timeseries.csv and figures.
    Run(RunArgs),
    /// Run several strategies on the same scenario: table, JSON, figures and report.html
    /// (no arguments: the paper's WLTC test, WLTC 3b, SOC 0.80, dry, into ./runs/).
    Compare(CompareArgs),
    /// Hard stop: steady at --from-kmh, then the demand ramps to z·m·g·R_t until standstill.
    Stop(StopArgs),
    /// Every scenario with every strategy, in parallel: suite.csv, suite.md, report.html.
    Suite(SuiteArgs),
    /// List the named scenarios.
    Scenarios,
    /// List the embedded drive cycles.
    Cycles,
    /// Vehicle parameters.
    Vehicle(VehicleArgs),
    /// Time whole WLTC 3b runs (median of repeated runs; build with --release).
    Bench(BenchArgs),
    /// Solve one NMPC problem instance and print the solution as JSON (docs/nmpc.md).
    Solve(SolveArgs),
    /// The fault sweep: every fault kind × severity × onset × strategy on hard stops, each
    /// against the same stop without the fault and beside the friction-only car; prints a
    /// table per fault kind and the worst cases, writes faults.csv.
    Faults(FaultsArgs),
}

#[derive(Args)]
struct FaultsArgs {
    /// Run the reduced grid (three onsets: during, just after and well after the demand ramp)
    /// instead of the full one.
    #[arg(long)]
    reduced: bool,
    /// Vehicle TOML (any subset of the keys of `vehicle --print-default`); default: the
    /// embedded car.
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Output folder for faults.csv.
    #[arg(long, value_name = "DIR", default_value = "runs/faults")]
    out: PathBuf,
    /// Overwrite an earlier sweep in --out.
    #[arg(long)]
    force: bool,
    /// How many of the worst cases to print.
    #[arg(long, default_value_t = 10)]
    worst: usize,
    /// Comma-separated strategies.
    #[arg(long, value_delimiter = ',', default_value = "friction,parallel,series,nmpc")]
    strategies: Vec<StrategyKind>,
}

#[derive(Args)]
struct SolveArgs {
    /// Problem instance JSON (schema in docs/nmpc.md; `--example` prints one).
    #[arg(long, value_name = "FILE", required_unless_present = "example")]
    problem: Option<PathBuf>,
    /// Print a valid problem instance instead of solving.
    #[arg(long, conflicts_with = "problem")]
    example: bool,
    /// Do not solve: evaluate the cost, prediction and violations at the file's
    /// `initial_guess_nm` (required, inside the box); status `evaluated`. For checking another
    /// solver's plan in this OCP (benches/peers/).
    #[arg(long, requires = "problem")]
    evaluate: bool,
}

#[derive(Args, Clone)]
struct CommonArgs {
    /// Vehicle TOML file (a partial file overrides the defaults; see `vehicle --print-default`).
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Named scenario (see `scenarios`): sets the run kind, cycle, road and SOC.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["road", "soc0"])]
    scenario: Option<String>,
    /// Road surface preset [default: dry].
    #[arg(long, value_enum)]
    road: Option<Road>,
    /// Initial state of charge, fraction [default: 0.8].
    #[arg(long)]
    soc0: Option<f64>,
    /// Switch the ABS off.
    #[arg(long)]
    no_abs: bool,
    /// Fault schedule TOML (`[[fault]]` tables; see `crate::fault`), added to the
    /// scenario's own faults.
    #[arg(long, value_name = "FILE")]
    fault: Option<PathBuf>,
    /// Plant integration step, s (with --plant-step-tol: the finest step).
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    plant_dt: f64,
    /// Adaptive plant step: its local error tolerance, m/s (e.g. 1e-4). Steps up to the
    /// control period while cruising, --plant-dt under ABS and near the μ peak, by step
    /// doubling (docs/performance.md). Off by default: the fixed step --plant-dt.
    #[arg(long, value_name = "M/S")]
    plant_step_tol: Option<f64>,
    /// Time-series recording rate, Hz.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    record_hz: f64,
    /// The time series's file: `csv` (timeseries.csv, 7 significant digits) or `parquet`
    /// (timeseries.parquet, exact doubles, one column per field; pandas and polars read it).
    #[arg(long, value_enum, default_value_t = TimeseriesFormat::Csv, value_name = "FORMAT")]
    timeseries_format: TimeseriesFormat,
    /// Skip the PNG figures.
    #[arg(long)]
    no_figures: bool,
    /// Overwrite results already in the output folder.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    nmpc: NmpcArgs,
}

#[derive(Args, Clone)]
struct NmpcArgs {
    /// NMPC horizon N (steps).
    #[arg(long, value_name = "N")]
    horizon: Option<usize>,
    /// NMPC control period Δt, s (also the control period of the closed loop).
    #[arg(long, value_name = "S")]
    dt_control: Option<f64>,
    /// NMPC weights w_u,w_s,w_p.
    #[arg(long, value_name = "WU,WS,WP", value_delimiter = ',')]
    weights: Option<Vec<f64>>,
    /// Switch off the NMPC's prediction-error feedback (SPEC §5.1 part b).
    #[arg(long)]
    no_error_feedback: bool,
    /// Gain α in (0, 1] of that feedback, the one-step error averaged as d̂ = (1 − α)·d̂ + α·e
    /// (docs/nmpc.md §3) [default: 1 for `nmpc`, the paper's raw error; 0.3 for
    /// `nmpc-actuators` and `nmpc-bbw`].
    #[arg(long, value_name = "A")]
    error_feedback_gain: Option<f64>,
    /// Apply an NMPC solve that did not converge but improved on its start as a suboptimal
    /// plan instead of falling back (docs/nmpc.md §3 step 4, §6.5).
    #[arg(long)]
    accept_suboptimal: bool,
    /// NMPC iteration budget per solve [default: 50].
    #[arg(long, value_name = "N")]
    max_iterations: Option<usize>,
    /// `nmpc-actuators` and `nmpc-bbw` solve also while ABS modulates, which their predictions
    /// do not model (by default they hold; docs/nmpc.md §8.1, §9.2). The paper's `nmpc`
    /// always solves.
    #[arg(long)]
    solve_under_abs: bool,
    /// Real-time option: a wall-clock budget per NMPC solve, µs (e.g. 10000, one control
    /// period); a solve that runs out applies its iterate as a suboptimal plan if it took a
    /// step, else falls back. Off by default: the iteration budget alone
    /// bounds a solve and results do not depend on the machine's load.
    #[arg(long, value_name = "US")]
    real_time_budget_us: Option<f64>,
    /// NMPC prediction model's integration of a period: `linearly_implicit_euler` (default,
    /// one step, real-time) or `sdirk2` (substeps of an L-stable SDIRK with the wheel lock:
    /// accurate at low speed, costlier; docs/nmpc.md §1.2, §6.4).
    #[arg(long, value_name = "SCHEME", value_parser = ["linearly_implicit_euler", "sdirk2"])]
    prediction: Option<String>,
}

#[derive(Args)]
struct RunArgs {
    /// Embedded cycle name (see `cycles`) or a CSV file [default: wltc3b].
    #[arg(long, conflicts_with = "scenario")]
    cycle: Option<String>,
    /// Blending strategy.
    #[arg(long, value_enum, default_value_t = StrategyKind::Series)]
    strategy: StrategyKind,
    /// Output folder [default: runs/<strategy>-<cycle or scenario>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args)]
struct CompareArgs {
    /// Embedded cycle name or a CSV file [default: wltc3b].
    #[arg(long, conflicts_with = "scenario")]
    cycle: Option<String>,
    /// Comma-separated strategies.
    #[arg(long, value_delimiter = ',', default_value = "friction,parallel,series,nmpc")]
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
    #[arg(long, default_value_t = 100.0, conflicts_with = "scenario")]
    from_kmh: f64,
    /// Braking intensity z (demand z·m·g·R_t).
    #[arg(long, default_value_t = 0.8, conflicts_with = "scenario")]
    intensity: f64,
    /// Ramp time of the demand, s.
    #[arg(long, default_value_t = 0.3, conflicts_with = "scenario")]
    ramp_s: f64,
    /// Not the SPEC stop: after the ramp a closed-loop test driver trims the demand (PI on the
    /// deceleration, +50 %/−30 % at most) to hold z·g. By default the demand is open loop:
    /// ramp to z·m·g·R_t and hold until standstill.
    #[arg(long, conflicts_with = "scenario")]
    hold_decel: bool,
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
struct SuiteArgs {
    /// Comma-separated strategies.
    #[arg(long, value_delimiter = ',', default_value = "friction,parallel,series,nmpc")]
    strategies: Vec<StrategyKind>,
    /// Comma-separated scenarios [default: all].
    #[arg(long, value_delimiter = ',')]
    scenarios: Option<Vec<String>>,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "runs/suite")]
    out: PathBuf,
    /// Vehicle TOML file.
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the PNG figures.
    #[arg(long)]
    no_figures: bool,
    /// Overwrite results already in the output folder.
    #[arg(long)]
    force: bool,
    /// The NMPC strategies apply a solve that did not converge but improved on its start as a
    /// suboptimal plan instead of falling back (docs/nmpc.md §3 step 4, §6.5).
    #[arg(long)]
    accept_suboptimal: bool,
    /// The NMPC strategies' iteration budget per solve [default: 50].
    #[arg(long, value_name = "N")]
    max_iterations: Option<usize>,
    /// `nmpc-actuators` and `nmpc-bbw` solve also while ABS modulates (by default they hold;
    /// docs/nmpc.md §8.1, §9.2).
    #[arg(long)]
    solve_under_abs: bool,
    /// The NMPC strategies' prediction model: `linearly_implicit_euler` (default, one step,
    /// real-time) or `sdirk2` (accurate at low speed, costlier; docs/nmpc.md §1.2, §6.4).
    #[arg(long, value_name = "SCHEME", value_parser = ["linearly_implicit_euler", "sdirk2"])]
    prediction: Option<String>,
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

/// The vehicle file (or the defaults), validated as every command validates it.
fn load_vehicle(path: &Option<PathBuf>, no_abs: bool) -> Result<VehicleConfig> {
    job::load_vehicle(path.as_deref(), no_abs)
}

/// The library's run options for the common flags.
fn options(c: &CommonArgs) -> RunOptions {
    RunOptions {
        road: c.road.unwrap_or(Road::Dry),
        soc0: c.soc0.unwrap_or(0.8),
        plant_dt_s: c.plant_dt,
        plant_step_tolerance_mps: c.plant_step_tol,
        record_hz: c.record_hz,
        record: true,
        timeseries_format: c.timeseries_format,
        fault_file: c.fault.clone(),
        faults: Vec::new(),
        vehicle_file: c.vehicle.clone(),
        command_line: std::env::args().collect(),
        nmpc: nmpc_options(&c.nmpc),
    }
}

/// The library's NMPC options for the NMPC flags.
fn nmpc_options(a: &NmpcArgs) -> NmpcOptions {
    NmpcOptions {
        horizon: a.horizon,
        dt_control_s: a.dt_control,
        weights: a.weights.clone(),
        error_feedback: !a.no_error_feedback,
        error_feedback_gain: a.error_feedback_gain,
        accept_suboptimal: a.accept_suboptimal,
        max_iterations: a.max_iterations,
        real_time_budget_us: a.real_time_budget_us,
        prediction: a.prediction.as_deref().map(|p| match p {
            "sdirk2" => PredictionScheme::Sdirk2,
            _ => PredictionScheme::LinearlyImplicitEuler,
        }),
        hold_under_abs: !a.solve_under_abs,
    }
}

fn settings(c: &CommonArgs) -> Result<SimSettings> {
    options(c).settings()
}

/// The strategy spec with the NMPC flags applied.
fn spec(kind: StrategyKind, a: &NmpcArgs, control_dt_s: f64) -> Result<StrategySpec> {
    nmpc_options(a).spec(kind, control_dt_s)
}

/// The car, settings and strategy spec a single run of `job` uses, validated.
fn prepare_single(kind: StrategyKind, common: &CommonArgs) -> Result<(VehicleConfig, SimSettings, StrategySpec)> {
    let car = load_vehicle(&common.vehicle, common.no_abs)?;
    let s = settings(common)?;
    let spec = spec(kind, &common.nmpc, s.control_dt_s)?;
    Ok((car, s, spec))
}

fn single(job: Job, kind: StrategyKind, common: &CommonArgs, out: Option<PathBuf>) -> Result<()> {
    let (car, s, spec) = prepare_single(kind, common)?;
    let dir = out.unwrap_or_else(|| PathBuf::from(format!("runs/{}-{}", kind, job.label())));
    let out = job::run_single(&job, &car, &s, &spec, &dir, common.force, !common.no_figures)?;
    warn_about(&out.summary);
    say!("{}", report::human_summary(&out.summary));
    say!("  wrote {}", dir.display());
    out.check_energy_balance(ENERGY_BALANCE_TOLERANCE)
}

/// The run's warnings (`summary.json` `warnings`) on stderr.
fn warn_about(s: &Summary) {
    for w in &s.warnings {
        eprintln!("warning: {} on {}: {w}", s.strategy, s.cycle);
    }
}

fn job_from(scenario: &Option<String>, fallback: impl FnOnce() -> Result<Job>) -> Result<Job> {
    match scenario {
        Some(name) => Job::scenario(name),
        None => fallback(),
    }
}

fn run_job(a: &RunArgs) -> Result<Job> {
    job_from(&a.common.scenario, || {
        Ok(Job::Cycle(Cycle::load(a.cycle.as_deref().unwrap_or("wltc3b"))?))
    })
}

fn cmd_run(a: RunArgs) -> Result<()> {
    let job = run_job(&a)?;
    single(job, a.strategy, &a.common, a.out)
}

fn stop_job(a: &StopArgs) -> Result<Job> {
    job_from(&a.common.scenario, || {
        Ok(Job::Stop(StopSpec {
            from_kmh: a.from_kmh,
            intensity: a.intensity,
            ramp_s: a.ramp_s,
            hold_deceleration: a.hold_decel,
            ..StopSpec::default()
        }))
    })
}

fn cmd_stop(a: StopArgs) -> Result<()> {
    let job = stop_job(&a)?;
    let out = a
        .out
        .clone()
        .or_else(|| Some(PathBuf::from(format!("runs/stop-{}", a.strategy))));
    single(job, a.strategy, &a.common, out)
}

/// What `compare` runs: the car, settings, job and one validated spec per strategy.
fn prepare_compare(a: &CompareArgs) -> Result<(VehicleConfig, SimSettings, Job, Vec<StrategySpec>)> {
    if a.strategies.is_empty() {
        return Err(Error::Usage("--strategies needs at least one strategy".into()));
    }
    let car = load_vehicle(&a.common.vehicle, a.common.no_abs)?;
    let s = settings(&a.common)?;
    let job = job_from(&a.common.scenario, || {
        Ok(Job::Cycle(Cycle::load(a.cycle.as_deref().unwrap_or("wltc3b"))?))
    })?;
    let specs = a
        .strategies
        .iter()
        .map(|k| spec(*k, &a.common.nmpc, s.control_dt_s))
        .collect::<Result<Vec<_>>>()?;
    Ok((car, s, job, specs))
}

fn cmd_compare(a: CompareArgs) -> Result<()> {
    let (car, s, job, specs) = prepare_compare(&a)?;
    let od = OutputDir::create(&a.out, "comparison.json", a.common.force)?;
    let work = od.path().to_path_buf();
    let mut outs = Vec::new();
    let mut broken = Vec::new();
    for (kind, sp) in a.strategies.iter().zip(&specs) {
        eprintln!("running {kind} on {} ...", job.label());
        let dir = work.join(kind.name());
        let out = job.run_into(&car, &s, sp, &dir)?;
        write_one(&dir, &out, job.kind(), !a.common.no_figures)?;
        if let Err(e) = out.check_energy_balance(ENERGY_BALANCE_TOLERANCE) {
            broken.push(e.to_string());
        }
        warn_about(&out.summary);
        outs.push(out);
    }
    job::write_comparison(&work, &job, &car, &s, &outs, !a.common.no_figures)?;
    let summaries: Vec<Summary> = outs.iter().map(|o| o.summary.clone()).collect();
    od.commit()?;
    say!("{}", report::comparison_markdown(&summaries));
    say!(
        "wrote {}/comparison.json, comparison.md, report.html and one folder per strategy",
        a.out.display()
    );
    if !broken.is_empty() {
        return Err(Error::Physics(broken.join("\n")));
    }
    Ok(())
}

/// The NMPC options of a suite: the defaults, with the suite's `--accept-suboptimal`,
/// `--max-iterations`, `--solve-under-abs` and `--prediction`.
fn suite_nmpc_args(a: &SuiteArgs) -> NmpcArgs {
    NmpcArgs {
        horizon: None,
        dt_control: None,
        weights: None,
        no_error_feedback: false,
        error_feedback_gain: None,
        accept_suboptimal: a.accept_suboptimal,
        max_iterations: a.max_iterations,
        real_time_budget_us: None,
        prediction: a.prediction.clone(),
        solve_under_abs: a.solve_under_abs,
    }
}

/// What `suite` runs: the car and the scenarios (each once), with `--threads` and the NMPC
/// options checked.
fn prepare_suite(a: &SuiteArgs) -> Result<(VehicleConfig, Vec<Scenario>)> {
    if a.strategies.is_empty() {
        return Err(Error::Usage("--strategies needs at least one strategy".into()));
    }
    // A bad NMPC option is a usage error before any run, not a failure of each run.
    spec(
        StrategyKind::Nmpc,
        &suite_nmpc_args(a),
        SimSettings::default().control_dt_s,
    )?;
    let car = load_vehicle(&a.vehicle, false)?;
    let scenarios: Vec<Scenario> = match &a.scenarios {
        Some(names) => names.iter().map(|n| scenario::find(n)).collect::<Result<_>>()?,
        None => scenario::all(),
    };
    let mut seen = std::collections::BTreeSet::new();
    if let Some(dup) = scenarios.iter().find(|sc| !seen.insert(sc.name)) {
        return Err(Error::Usage(format!(
            "--scenarios names `{}` more than once; each scenario runs once",
            dup.name
        )));
    }
    if let Some(n) = a.threads.filter(|&n| n == 0 || n > MAX_THREADS) {
        return Err(Error::Usage(format!(
            "--threads {n}: must be in 1..={MAX_THREADS} (leave it out for one per core)"
        )));
    }
    Ok((car, scenarios))
}

fn cmd_suite(a: SuiteArgs) -> Result<()> {
    use rayon::prelude::*;
    let (car, scenarios) = prepare_suite(&a)?;
    let od = OutputDir::create(&a.out, "suite.csv", a.force)?;
    let work = od.path().to_path_buf();
    let base = SimSettings {
        inputs: RunInputs {
            vehicle_file: a.vehicle.as_ref().map(|p| p.display().to_string()),
            fault_file: None,
            command_line: std::env::args().collect(),
        },
        ..SimSettings::default()
    };
    let nmpc = suite_nmpc_args(&a);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Usage(format!("cannot start worker threads: {e}")))?;
    let total = (scenarios.len() * a.strategies.len()) as u64;
    let bar = progress_bar(total, "suite");
    // One task per scenario: its strategies run in order so its comparison figures can be made
    // and its time series dropped before the next; scenarios run in parallel.
    let results: Vec<report::SuiteScenario> = pool.install(|| {
        scenarios
            .par_iter()
            .map(|sc| {
                let job = Job::Scenario(sc.clone());
                let (eff_car, eff_s) = job.effective(&car, &base);
                let dir = work.join(sc.name);
                let mut rows = Vec::new();
                let mut outs = Vec::new();
                for &k in &a.strategies {
                    let r = spec(k, &nmpc, base.control_dt_s)
                        .and_then(|sp| job.run_into(&car, &base, &sp, &dir.join(k.name())))
                        .and_then(|o| {
                            write_one(&dir.join(k.name()), &o, job.kind(), !a.no_figures)?;
                            o.check_energy_balance(ENERGY_BALANCE_TOLERANCE)?;
                            Ok(o)
                        });
                    bar.inc(1);
                    match r {
                        Ok(o) => {
                            warn_about(&o.summary);
                            rows.push((k.name().to_string(), Ok(o.summary.clone())));
                            outs.push(o);
                        }
                        Err(e) => rows.push((k.name().to_string(), Err(e.to_string()))),
                    }
                }
                let mut figs = Vec::new();
                if !a.no_figures && !outs.is_empty() {
                    let runs: Vec<(&str, &[crate::sim::Sample])> = outs
                        .iter()
                        .map(|o| (o.summary.strategy.as_str(), o.series.as_slice()))
                        .collect();
                    match figures::compare_figures(&dir, &runs, eff_car.roads.get(eff_s.road).slip_limit, job.kind()) {
                        Ok(f) => figs = f,
                        Err(e) => rows.push(("figures".into(), Err(e.to_string()))),
                    }
                }
                report::SuiteScenario {
                    name: sc.name.to_string(),
                    description: job.describe(&eff_s),
                    vehicle: eff_car,
                    rows,
                    figures: figs,
                }
            })
            .collect()
    });
    bar.finish_and_clear();
    report::write_suite(&work, &results)?;
    od.commit()?;
    say!("{}", report::suite_markdown(&results));
    say!(
        "wrote {}/suite.csv, suite.md, report.html and a folder per scenario",
        a.out.display()
    );
    let failed: Vec<String> = results
        .iter()
        .flat_map(|s| {
            s.rows
                .iter()
                .filter_map(move |(k, r)| r.as_ref().err().map(|e| format!("{}/{}: {}", s.name, k, e)))
        })
        .collect();
    if !failed.is_empty() {
        return Err(Error::RunsFailed {
            count: failed.len(),
            details: failed.join("\n"),
        });
    }
    Ok(())
}

fn cmd_scenarios() -> Result<()> {
    for s in scenario::all() {
        say!("{:<14} {}", s.name, s.description);
    }
    Ok(())
}

fn cmd_cycles() -> Result<()> {
    say!(
        "{:<8} {:>10} {:>13} {:>10} {:>11}",
        "name",
        "duration_s",
        "distance_km",
        "max_kmh",
        "mean_kmh"
    );
    for name in EMBEDDED {
        let c = Cycle::embedded(name)?.summary();
        say!(
            "{:<8} {:>10.0} {:>13.3} {:>10.1} {:>11.1}",
            c.name,
            c.duration_s,
            c.distance_km,
            c.max_speed_kmh,
            c.mean_speed_kmh
        );
    }
    Ok(())
}

fn cmd_vehicle(a: VehicleArgs) -> Result<()> {
    if let Some(p) = &a.check {
        let car = load_vehicle(&Some(p.clone()), false)?;
        say_raw!("{}", toml::to_string(&car).map_err(|e| Error::Usage(e.to_string()))?);
        return Ok(());
    }
    if a.print_default {
        say_raw!("{DEFAULT_VEHICLE_TOML}");
        return Ok(());
    }
    Err(Error::Usage("vehicle: pass --print-default or --check FILE".into()))
}

fn cmd_faults(a: FaultsArgs) -> Result<()> {
    use crate::fault_sweep::{run, summarize, SweepGrid};
    let car = load_vehicle(&a.vehicle, false)?;
    if a.strategies.is_empty() {
        return Err(Error::Usage("--strategies needs at least one strategy".into()));
    }
    let mut grid = if a.reduced {
        SweepGrid::reduced()
    } else {
        SweepGrid::full()
    };
    grid.strategies = a.strategies.clone();
    let od = OutputDir::create(&a.out, "faults.csv", a.force)?;
    let bar = progress_bar(grid.len() as u64, "faults");
    let t = std::time::Instant::now();
    let mut cases = run(&car, &grid, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let limit = 3.0 * car.brakes.time_constant_s;
    let ramp_end = crate::settings::StopSpec::default().ramp_s;
    // Per kind, in the grid's order (before sorting by recovery).
    let kinds = summarize(&cases, limit, ramp_end);
    cases.sort_by(|x, y| y.recovered_after_s.total_cmp(&x.recovered_after_s));
    let beyond: usize = kinds.iter().map(|k| k.late).sum();
    let conventional: usize = kinds.iter().map(|k| k.explained).sum();
    let mut csv = String::from(
        "stop,strategy,fault,severity,onset_after_brake_s,excess_short_s,recovered_after_s,max_excess_nm,detected_after_s,stopping_distance_m,baseline_stopping_distance_m,friction_only_short_s\n",
    );
    for c in &cases {
        let kind = serde_json::to_value(c.fault.kind).unwrap_or_default();
        let severity: Vec<String> = kind
            .as_object()
            .map(|o| {
                o.iter()
                    .filter(|(k, _)| *k != "kind")
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect()
            })
            .unwrap_or_default();
        csv.push_str(&format!(
            "{},{},{},{},{},{:.3},{:.3},{:.1},{},{:.2},{:.2},{:.3}\n",
            c.stop,
            c.strategy,
            c.fault.kind.name(),
            severity.join(" ").replace(',', ";"),
            c.onset_after_brake_s,
            c.excess_short_s,
            c.recovered_after_s,
            c.max_excess_nm,
            c.detected_after_s.map_or(String::new(), |d| format!("{d:.3}")),
            c.stopping_distance_m[0],
            c.stopping_distance_m[1],
            c.friction_only_short_s
        ));
    }
    crate::output::write_atomic(&od.path().join("faults.csv"), csv.as_bytes())?;
    od.commit()?;
    let mut reference: Vec<String> = Vec::new();
    for c in &cases {
        let r = format!("{} {:.2} s", c.stop, c.friction_only_short_s);
        if !reference.contains(&r) {
            reference.push(r);
        }
    }
    reference.sort();
    // The rest first, worst first.
    cases.sort_by_key(|c| !c.is_late(limit) || c.explained_by_friction_only(ramp_end));
    say!(
        "{} cases in {:.0} s: {beyond} recover later than 3·τ_h = {limit:.2} s after the onset.\n  \
         {conventional} of them start at or before the end of the {ramp_end} s demand ramp and are short no longer \
         than a car braking with friction alone is in the same stop ({}): a conventional car's brake lag.\n  \
         The other {}; worst {} of all:",
        cases.len(),
        t.elapsed().as_secs_f64(),
        reference.join(", "),
        beyond - conventional,
        a.worst.min(cases.len())
    );
    let secs = |x: f64| {
        if x > 0.0 {
            format!("{x:.2} s")
        } else {
            "–".to_string()
        }
    };
    say!(
        "| fault | cases | beyond 3·τ_h | of these: by the ramp's end, short no longer than friction alone | the others | longest short beyond the baseline | of the others |"
    );
    say!("|---|---:|---:|---:|---:|---:|---:|");
    for k in &kinds {
        say!(
            "| {} | {} | {} | {} | {} | {} | {} |",
            k.kind,
            k.cases,
            k.late,
            k.explained,
            k.late - k.explained,
            secs(k.longest_short_s),
            secs(k.longest_short_unexplained_s)
        );
    }
    say!("");
    say!("| stop | strategy | fault | onset after brake s | short beyond baseline s | recovered after s | max missing N·m | detected after s |");
    say!("|---|---|---|---:|---:|---:|---:|---:|");
    for c in cases.iter().take(a.worst) {
        say!(
            "| {} | {} | {} | {:+.2} | {:.3} | {:.3} | {:.0} | {} |",
            c.stop,
            c.strategy,
            serde_json::to_string(&c.fault.kind)
                .unwrap_or_default()
                .replace('"', ""),
            c.onset_after_brake_s,
            c.excess_short_s,
            c.recovered_after_s,
            c.max_excess_nm,
            c.detected_after_s.map_or("–".to_string(), |d| format!("{d:.3}"))
        );
    }
    say!("  wrote {}/faults.csv", a.out.display());
    Ok(())
}

fn check_bench(a: &BenchArgs) -> Result<()> {
    if a.runs == 0 {
        return Err(Error::Usage("--runs must be at least 1".into()));
    }
    Ok(())
}

fn cmd_bench(a: BenchArgs) -> Result<()> {
    check_bench(&a)?;
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b")?;
    let s = SimSettings::default();
    let mut times = Vec::with_capacity(a.runs);
    for i in 0..a.runs {
        let mut strategy =
            StrategySpec::new(a.strategy).build(&crate::vehicle_model::VehicleModel::new(&car, s.road)?)?;
        let t = std::time::Instant::now();
        let out = run_cycle(&car, &cycle, strategy.as_mut(), &s)?;
        let el = t.elapsed().as_secs_f64();
        eprintln!("run {}: {:.3} s (eta_reg {:.4})", i + 1, el, out.summary.recovery_rate);
        times.push(el);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    say!(
        "WLTC 3b ({} s simulated, plant 1 ms, recording 100 Hz) with {}: median {:.3} s over {} runs = {:.0}x real time",
        cycle.duration_s(),
        a.strategy,
        median,
        a.runs,
        cycle.duration_s() / median
    );
    Ok(())
}

fn cmd_solve(a: SolveArgs) -> Result<()> {
    if a.example {
        say!("{}", crate::optimizer::problem_file::example_json());
        return Ok(());
    }
    let path = a
        .problem
        .ok_or_else(|| Error::Usage("solve: pass --problem FILE.json or --example".into()))?;
    let v = if a.evaluate {
        crate::optimizer::problem_file::evaluate_file(&path)?
    } else {
        crate::optimizer::problem_file::solve_file(&path)?
    };
    say!("{}", serde_json::to_string_pretty(&v).expect("solution serialises"));
    Ok(())
}

/// The `brakeblend` program: parses `std::env::args()`, runs the command, and returns the exit
/// status (0 success; 2 bad input or usage; 3 a physics check failed; 4 some suite runs
/// failed).
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => cmd_run(a),
        Command::Compare(a) => cmd_compare(a),
        Command::Stop(a) => cmd_stop(a),
        Command::Suite(a) => cmd_suite(a),
        Command::Scenarios => cmd_scenarios(),
        Command::Cycles => cmd_cycles(),
        Command::Vehicle(a) => cmd_vehicle(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Faults(a) => cmd_faults(a),
        Command::Solve(a) => cmd_solve(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                Error::Physics(_) => ExitCode::from(3),
                Error::RunsFailed { .. } => ExitCode::from(4),
                _ => ExitCode::from(2),
            }
        }
    }
}

/// Parses the command line `args` (program name first) and builds what the command would run
/// with — the vehicle, the cycle or stop or scenario, the simulation settings and every
/// strategy's spec — through the same code and validation as [`main`], without running or
/// writing anything. `Err` is what `main` would report (exit status 2); a `--help` or
/// `--version` request is an `Err` carrying that text.
pub fn check_args<I, T>(args: I) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = Cli::try_parse_from(args).map_err(|e| Error::Usage(e.to_string()))?;
    match cli.command {
        Command::Run(a) => {
            run_job(&a)?;
            prepare_single(a.strategy, &a.common).map(drop)
        }
        Command::Stop(a) => {
            let job = stop_job(&a)?;
            let (car, s, _) = prepare_single(a.strategy, &a.common)?;
            check_stop(&job, &car, &s)
        }
        Command::Compare(a) => prepare_compare(&a).map(drop),
        Command::Suite(a) => prepare_suite(&a).map(drop),
        Command::Faults(a) => load_vehicle(&a.vehicle, false).map(drop),
        Command::Vehicle(a) => match &a.check {
            Some(p) => load_vehicle(&Some(p.clone()), false).map(drop),
            None => Ok(()),
        },
        Command::Bench(a) => check_bench(&a),
        Command::Solve(_) | Command::Scenarios | Command::Cycles => Ok(()),
    }
}

/// A stop job's start speed against the car's top speed (what `ClosedLoop::run_stop` checks
/// first).
fn check_stop(job: &Job, car: &VehicleConfig, s: &SimSettings) -> Result<()> {
    job.check(car, s)
}

/// Most worker threads `suite --threads` accepts (a suite has at most a few hundred runs).
const MAX_THREADS: usize = 256;

/// A progress bar on stderr when it is a terminal; hidden otherwise (CI, pipes).
fn progress_bar(total: u64, label: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(label.to_string());
    bar
}
