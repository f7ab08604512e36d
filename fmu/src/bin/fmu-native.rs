//! The native closed loop's control periods, for the FMU tests (`fmu/tests/test_fmu.py`).
//!
//! `fmu-native frames --scenario wltc3b|stop [--strategy S] [--seconds T] --out FILE.csv`
//! runs the native loop (the library's plant, demand source and `BrakeEcu`, fixed 1 ms plant
//! step, 10 ms control period, as `brakeblend run` / `brakeblend stop` with their defaults) and
//! writes one row per control period: the sensor frame and drive force the ECU got (columns
//! named as the controller FMU's inputs) and the command it sent (named as its outputs), every
//! number in Rust's shortest round-trip text (exact doubles).
//!
//! The loop is written out here to see the ECU's inputs and outputs; it is checked against the
//! library's own `ClosedLoop` on the same run: the frames the strategy is given there (caught
//! by a wrapping strategy) must equal this loop's, bit for bit, or the command fails.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::ecu::BrakeEcu;
use brakeblend::plant::Plant;
use brakeblend::sim::demand::{CycleDriver, DemandSource, ScriptedStop};
use brakeblend::sim::record::StopTracker;
use brakeblend::sim::{ClosedLoop, SimSettings, StopSpec, STOP_TIME_LIMIT_S};
use brakeblend::strategy::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, Strategy, StrategyKind};
use brakeblend::vehicle_model::VehicleModel;
use std::io::Write;
use std::sync::{Arc, Mutex};

/// A strategy that records every frame it is asked about.
struct Recording {
    inner: Box<dyn Strategy>,
    frames: Arc<Mutex<Vec<SensorFrame>>>,
}

impl Strategy for Recording {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn command(&mut self, frame: &SensorFrame) -> BrakeCommand {
        self.frames.lock().expect("one thread").push(*frame);
        self.inner.command(frame)
    }
    fn stats(&self) -> Option<ControllerStats> {
        self.inner.stats()
    }
    fn solve_times(&self) -> Option<SolveTimes> {
        self.inner.solve_times()
    }
    fn fallbacks(&self) -> u64 {
        self.inner.fallbacks()
    }
}

struct Args {
    scenario: String,
    strategy: StrategyKind,
    seconds: Option<f64>,
    out: String,
}

fn parse() -> Result<Args, String> {
    let mut a = std::env::args().skip(1);
    if a.next().as_deref() != Some("frames") {
        return Err(
            "usage: fmu-native frames --scenario wltc3b|stop [--strategy S] [--seconds T] --out FILE.csv".into(),
        );
    }
    let mut args = Args {
        scenario: "wltc3b".into(),
        strategy: StrategyKind::Series,
        seconds: None,
        out: String::new(),
    };
    while let Some(flag) = a.next() {
        let value = a.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--scenario" => args.scenario = value,
            "--strategy" => args.strategy = StrategyKind::parse(&value).map_err(|e| e.to_string())?,
            "--seconds" => args.seconds = Some(value.parse().map_err(|e| format!("--seconds: {e}"))?),
            "--out" => args.out = value,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    if args.out.is_empty() {
        return Err("--out FILE.csv is required".into());
    }
    Ok(args)
}

/// One control period: the ECU's inputs and outputs.
struct Row {
    frame: SensorFrame,
    drive_force_n: f64,
    motor: f64,
    front: f64,
    rear: f64,
    by_wire: bool,
    motor_brake: f64,
    fallbacks: u64,
    degraded: bool,
}

fn run() -> Result<(), String> {
    let args = parse()?;
    let car = VehicleConfig::default();
    let settings = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let (per_control, _) = settings.validate().map_err(|e| e.to_string())?;
    let dt = settings.plant_dt_s;
    let control_dt = dt * per_control as f64;
    let plant = Plant::new(&car, settings.road).map_err(|e| e.to_string())?;
    let model = VehicleModel::of(&plant);
    let cycle;
    let stop = StopSpec::default();
    // The demand source, start speed, clock and end, as ClosedLoop::run_cycle / run_stop.
    let (mut demand, v0, t0, t_end, is_stop): (Box<dyn DemandSource>, f64, f64, f64, bool) =
        match args.scenario.as_str() {
            "stop" => (
                Box::new(ScriptedStop::new(&stop, &plant, 0.0)),
                brakeblend::units::kmh_to_mps(stop.from_kmh),
                0.0,
                stop.onset_s + STOP_TIME_LIMIT_S,
                true,
            ),
            name => {
                cycle = Cycle::load(name).map_err(|e| e.to_string())?;
                let t0 = cycle.time_s()[0];
                let end = *cycle.time_s().last().unwrap_or(&t0);
                (
                    Box::new(CycleDriver::new(&cycle, &plant, settings.driver)),
                    cycle.speed_at(t0),
                    t0,
                    end,
                    false,
                )
            }
        };
    let t_end = args.seconds.map_or(t_end, |s| t_end.min(t0 + s));
    let mut strategy = args.strategy.build(&model);
    let mut ecu = BrakeEcu::new(&model);
    let mut state = plant.rolling_state(v0, settings.soc0);
    state.time_s = t0;
    let mut tracker = is_stop.then(|| StopTracker::new(v0));
    let n_control = ((t_end - t0) / control_dt).round().max(0.0) as usize;
    let mut rows = Vec::with_capacity(n_control);
    let mut steps: usize = 0;
    for k in 0..n_control {
        let t = t0 + k as f64 * control_dt;
        let d = demand.demand(t, state.v_mps, control_dt);
        let frame = SensorFrame {
            time_s: t,
            ..plant.measure(&state, control_dt, d.brake_torque_nm)
        };
        let out = ecu.control(&frame, d.force_n, strategy.as_mut());
        rows.push(Row {
            frame,
            drive_force_n: d.force_n,
            motor: out.command.motor_torque_nm,
            front: out.command.friction_front_nm,
            rear: out
                .command
                .friction_rear_nm
                .unwrap_or_else(|| model.brake().rear_torque(out.command.friction_front_nm)),
            by_wire: out.command.friction_rear_nm.is_some(),
            motor_brake: out.motor_brake_nm,
            fallbacks: strategy.fallbacks(),
            degraded: ecu.supervisor().degraded(),
        });
        if d.braking_onset {
            if let Some(st) = tracker.as_mut() {
                st.brake_onset(&state);
            }
        }
        for _ in 0..per_control {
            let (v_before, x_before) = (state.v_mps, state.position_m);
            let o = plant.step(&mut state, &out.command, dt);
            steps += 1;
            state.time_s = t0 + steps as f64 * dt;
            if let Some(st) = tracker.as_mut() {
                st.plant_step(v_before, x_before, &state, &o, plant.slip_limit(), dt);
            }
        }
        if tracker.as_ref().is_some_and(|s| s.stopped()) {
            break;
        }
    }

    // The same run through the library's ClosedLoop, its frames caught.
    let frames = Arc::new(Mutex::new(Vec::new()));
    let mut recording = Recording {
        inner: args.strategy.build(&model),
        frames: frames.clone(),
    };
    let native = ClosedLoop::new(&car, &settings).map_err(|e| e.to_string())?;
    if is_stop {
        native.run_stop(&stop, &mut recording).map_err(|e| e.to_string())?;
    } else {
        let cycle = Cycle::load(&args.scenario).map_err(|e| e.to_string())?;
        let mut driver = CycleDriver::new(&cycle, native.plant(), settings.driver);
        native
            .run(&args.scenario, v0, t0, t_end, &mut driver, &mut recording)
            .map_err(|e| e.to_string())?;
    }
    let caught = frames.lock().expect("one thread");
    if caught.len() != rows.len() || caught.iter().zip(&rows).any(|(a, r)| *a != r.frame) {
        let first = caught.iter().zip(&rows).position(|(a, r)| *a != r.frame);
        return Err(format!(
            "this loop's frames differ from ClosedLoop's: {} vs {} periods, first difference at period {first:?}",
            rows.len(),
            caught.len()
        ));
    }

    let mut w = std::io::BufWriter::new(std::fs::File::create(&args.out).map_err(|e| format!("{}: {e}", args.out))?);
    let io = |e: std::io::Error| e.to_string();
    writeln!(
        w,
        "time_s,dt_s,demand_nm,drive_force_n,v_mps,omega_front_radps,omega_rear_radps,soc,charge_current_limit_a,\
         charge_power_limit_w,battery_ocv_v,battery_temperature_c,motor_torque_nm,slip_limit,abs_active_front,abs_active_rear,\
         motor_torque_cmd_nm,friction_front_cmd_nm,friction_rear_cmd_nm,rear_by_wire,motor_brake_cmd_nm,fallbacks,degraded"
    )
    .map_err(io)?;
    for r in &rows {
        let f = &r.frame;
        writeln!(
            w,
            "{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{},{},{:?},{:?},{:?},{},{:?},{},{}",
            f.time_s,
            f.dt_s,
            f.demand_nm,
            r.drive_force_n,
            f.v_mps,
            f.omega_front,
            f.omega_rear,
            f.soc,
            f.charge_current_limit_a,
            f.charge_power_limit_w,
            f.battery_ocv_v,
            f.battery_temperature_c,
            f.motor_torque_nm,
            f.slip_limit,
            u8::from(f.abs_active[0]),
            u8::from(f.abs_active[1]),
            r.motor,
            r.front,
            r.rear,
            u8::from(r.by_wire),
            r.motor_brake,
            r.fallbacks,
            u8::from(r.degraded)
        )
        .map_err(io)?;
    }
    w.flush().map_err(io)?;
    eprintln!(
        "fmu-native: {} control periods of {} with {} written to {} (frames equal ClosedLoop's)",
        rows.len(),
        args.scenario,
        args.strategy,
        args.out
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("fmu-native: {e}");
        std::process::exit(1);
    }
}
