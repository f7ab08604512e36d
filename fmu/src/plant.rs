//! The plant FMU (`brakeblend_plant`): brakeblend's car ([`brakeblend::plant::Plant`]: body
//! with load transfer, Pacejka tyres, wheels, motor, battery, hydraulic brakes, ABS) taking its
//! own fixed steps of `plant_step_s` within each communication step, the actuator commands
//! held over the step.
//!
//! It also carries the native loop's demand source (parameter `demand`): `cycle` (a drive
//! cycle followed by the SPEC §4 driver, [`brakeblend::driver::Driver`]), `stop` (the SPEC §7
//! hard stop, [`ScriptedStop`]) or `external` (the host gives `braking_demand_nm`). The
//! driver samples the true speed every `control_period_s`, as in the native loop, and its
//! demand is an output for the controller. The energy terms are the native run's own
//! accumulators ([`Metrics`], [`StopTracker`]), so the FMU's η_reg, E_brk and stopping
//! distance are the figures `summary.json` would give for the same commands.

use crate::controller::{road, vehicle};
use crate::model::{ModelInfo, Simulator};
use crate::variables::{
    Values, Var,
    Variability::{Continuous, Discrete},
};
use brakeblend::braking_quality::BrakingQuality;
use brakeblend::cycle::Cycle;
use brakeblend::driver::Driver;
use brakeblend::metrics::{Metrics, RunContext, Summary, Timing};
use brakeblend::plant::{ActuatorCommand, Plant, PlantState, StepOutputs};
use brakeblend::provenance::Provenance;
use brakeblend::sim::demand::{DemandSample, DemandSource, ScriptedStop};
use brakeblend::sim::record::StopTracker;
use brakeblend::sim::{SimSettings, StopSpec};
use brakeblend::vehicle_model::VehicleModel;

/// The plant's value references (the variable's index in [`VARIABLES`]).
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum V {
    VehicleFile,
    Demand,
    Cycle,
    StopFromKmh,
    StopIntensity,
    StopRamp,
    StopOnset,
    StopHoldDeceleration,
    Soc0,
    V0,
    PlantStep,
    ControlPeriod,
    NoAbs,
    MotorCmd,
    FrictionFrontCmd,
    FrictionRearCmd,
    RearByWire,
    Road,
    BrakingDemand,
    VMps,
    OmegaFront,
    OmegaRear,
    MotorSpeed,
    Soc,
    ChargeCurrentLimit,
    ChargePowerLimit,
    BatteryOcv,
    BatteryVoltage,
    BatteryCurrent,
    BatteryTemperature,
    MotorTorque,
    FrictionFront,
    FrictionRear,
    SlipFront,
    SlipRear,
    SlipLimit,
    AbsFront,
    AbsRear,
    Position,
    DemandNm,
    DriveForce,
    TargetSpeed,
    Braking,
    RegenBattery,
    BrakingTotal,
    FrictionFrontEnergy,
    FrictionRearEnergy,
    MotorBraking,
    BatteryNet,
    RecoveryRate,
    Distance,
    EnergyResidual,
    Stopped,
    StoppingDistance,
    TimeToStop,
}

const fn vr(v: V) -> u32 {
    v as u32
}

/// The plant's variables: parameters, the actuator commands and road, then the sensor
/// signals, the driver's demand and the energy terms.
pub static VARIABLES: &[Var] = &[
    Var::string_parameter(vr(V::VehicleFile), "vehicle_file", "", "Vehicle TOML of the simulated car (brakeblend's format, over the defaults); empty: the embedded default car"),
    Var::string_parameter(
        vr(V::Demand),
        "demand",
        "cycle",
        "Demand source: cycle (the cycle and the SPEC 4 driver), stop (the SPEC 7 hard stop) or external (braking_demand_nm from the host)",
    ),
    Var::string_parameter(vr(V::Cycle), "cycle", "wltc3b", "Drive cycle (demand = cycle): an embedded name or a CSV file"),
    Var::real_parameter(vr(V::StopFromKmh), "stop_from_kmh", "km/h", 100.0, "Hard stop (demand = stop): start speed v0"),
    Var::real_parameter(vr(V::StopIntensity), "stop_intensity", "", 0.8, "Hard stop: braking intensity z (demand z*m*g*R_t)"),
    Var::real_parameter(vr(V::StopRamp), "stop_ramp_s", "s", 0.3, "Hard stop: time for the demand to ramp up"),
    Var::real_parameter(vr(V::StopOnset), "stop_onset_s", "s", 0.5, "Hard stop: steady running before brake onset"),
    Var::boolean_parameter(vr(V::StopHoldDeceleration), "stop_hold_deceleration", false, "Hard stop: the deceleration-holding test driver instead of the open-loop demand"),
    Var::real_parameter(vr(V::Soc0), "soc0", "", 0.8, "Initial state of charge, fraction"),
    Var::real_parameter(vr(V::V0), "v0_mps", "m/s", 0.0, "Initial speed (demand = external; a cycle starts at its first speed, a stop at stop_from_kmh)"),
    Var::real_parameter(vr(V::PlantStep), "plant_step_s", "s", 1e-3, "Fixed plant step; every communication step must be a whole multiple of it"),
    Var::real_parameter(vr(V::ControlPeriod), "control_period_s", "s", 0.01, "Period of the driver's demand (a whole multiple of plant_step_s)"),
    Var::boolean_parameter(vr(V::NoAbs), "no_abs", false, "Switch the hydraulic unit's ABS off"),
    Var::real_input(vr(V::MotorCmd), "motor_torque_cmd_nm", "N.m", Discrete, 0.0, "Motor torque command T_m (motor shaft; < 0 generating)"),
    Var::real_input(vr(V::FrictionFrontCmd), "friction_front_cmd_nm", "N.m", Discrete, 0.0, "Front friction torque command T_f1 >= 0"),
    Var::real_input(vr(V::FrictionRearCmd), "friction_rear_cmd_nm", "N.m", Discrete, 0.0, "Rear friction torque command T_f2 (used only when rear_by_wire)"),
    Var::boolean_input(vr(V::RearByWire), "rear_by_wire", false, "Drive the rear circuit with friction_rear_cmd_nm; false: the rear follows T_f1 by beta"),
    Var::integer_input(vr(V::Road), "road", 1, "Road: 1 dry, 2 wet, 3 snow, 4 ice (a change takes effect from the next step: a mu-jump)"),
    Var::real_input(vr(V::BrakingDemand), "braking_demand_nm", "N.m", Discrete, 0.0, "Braking demand T_total (demand = external): what counts as braking for E_reg"),
    Var::real_output(vr(V::VMps), "v_mps", "m/s", Continuous, "Vehicle speed (ideal sensor)"),
    Var::real_output(vr(V::OmegaFront), "omega_front_radps", "rad/s", Continuous, "Front wheel speed"),
    Var::real_output(vr(V::OmegaRear), "omega_rear_radps", "rad/s", Continuous, "Rear wheel speed"),
    Var::real_output(vr(V::MotorSpeed), "motor_speed_radps", "rad/s", Continuous, "Motor speed i_t*omega_front"),
    Var::real_output(vr(V::Soc), "soc", "", Continuous, "Battery state of charge, fraction"),
    Var::real_output(vr(V::ChargeCurrentLimit), "charge_current_limit_a", "A", Continuous, "BMS charge-current limit I_max"),
    Var::real_output(vr(V::ChargePowerLimit), "charge_power_limit_w", "W", Continuous, "BMS charge-power limit at the terminals"),
    Var::real_output(vr(V::BatteryOcv), "battery_ocv_v", "V", Continuous, "Battery open-circuit voltage"),
    Var::real_output(vr(V::BatteryVoltage), "battery_voltage_v", "V", Continuous, "Battery terminal voltage (last plant step)"),
    Var::real_output(vr(V::BatteryCurrent), "battery_current_a", "A", Continuous, "Battery current (last plant step; > 0 discharging)"),
    Var::real_output(vr(V::BatteryTemperature), "battery_temperature_c", "degC", Continuous, "Battery pack temperature"),
    Var::real_output(vr(V::MotorTorque), "motor_torque_nm", "N.m", Continuous, "Actual motor torque (< 0 generating)"),
    Var::real_output(vr(V::FrictionFront), "friction_front_nm", "N.m", Continuous, "Actual front friction torque"),
    Var::real_output(vr(V::FrictionRear), "friction_rear_nm", "N.m", Continuous, "Actual rear friction torque"),
    Var::real_output(vr(V::SlipFront), "slip_front", "", Continuous, "Front longitudinal slip (last plant step)"),
    Var::real_output(vr(V::SlipRear), "slip_rear", "", Continuous, "Rear longitudinal slip (last plant step)"),
    Var::real_output(vr(V::SlipLimit), "slip_limit", "", Discrete, "Slip limit s_max of the current road (an ideal road-friction estimate)"),
    Var::boolean_output(vr(V::AbsFront), "abs_active_front", "ABS modulates the front axle"),
    Var::boolean_output(vr(V::AbsRear), "abs_active_rear", "ABS modulates the rear axle"),
    Var::real_output(vr(V::Position), "position_m", "m", Continuous, "Position"),
    Var::real_output(vr(V::DemandNm), "demand_nm", "N.m", Discrete, "Braking demand T_total >= 0 of the demand source at the last sample (for the controller)"),
    Var::real_output(vr(V::DriveForce), "drive_force_n", "N", Discrete, "Driver's wheel force demand F at the last sample (> 0 traction)"),
    Var::real_output(vr(V::TargetSpeed), "target_speed_mps", "m/s", Discrete, "Target speed of the demand source at the last sample"),
    Var::boolean_output(vr(V::Braking), "braking", "The last sample's demand is a braking demand (T_total > 0)"),
    Var::real_output(vr(V::RegenBattery), "regen_battery_kj", "kJ", Continuous, "E_reg: charging energy at the battery terminals while braking (eq. 30)"),
    Var::real_output(vr(V::BrakingTotal), "braking_total_kj", "kJ", Continuous, "E_brk: braking energy at the wheels, friction plus motor (eq. 31)"),
    Var::real_output(vr(V::FrictionFrontEnergy), "friction_front_kj", "kJ", Continuous, "Front friction energy"),
    Var::real_output(vr(V::FrictionRearEnergy), "friction_rear_kj", "kJ", Continuous, "Rear friction energy"),
    Var::real_output(vr(V::MotorBraking), "motor_braking_kj", "kJ", Continuous, "Motor braking energy at the wheel"),
    Var::real_output(vr(V::BatteryNet), "battery_net_kj", "kJ", Continuous, "Net energy out of the battery at its terminals"),
    Var::real_output(vr(V::RecoveryRate), "recovery_rate", "", Continuous, "eta_reg = E_reg / E_brk (eq. 29), fraction"),
    Var::real_output(vr(V::Distance), "distance_m", "m", Continuous, "Distance driven since the start"),
    Var::real_output(vr(V::EnergyResidual), "energy_balance_residual_kj", "kJ", Continuous, "Residual of the SPEC 6 energy audit"),
    Var::boolean_output(vr(V::Stopped), "stopped", "Hard stop: the car has come to a standstill"),
    Var::real_output(vr(V::StoppingDistance), "stopping_distance_m", "m", Continuous, "Hard stop: distance from brake onset to standstill (so far)"),
    Var::real_output(vr(V::TimeToStop), "time_to_stop_s", "s", Continuous, "Hard stop: time from brake onset to standstill (so far)"),
];

/// The plant FMU.
pub static MODEL: ModelInfo = ModelInfo {
    identifier: "brakeblend_plant",
    description: "brakeblend front-wheel-drive EV: body, Pacejka tyres, wheels, motor, battery, hydraulic brakes and ABS, with the native loop's drive-cycle driver or hard stop as demand source and the SPEC 6 energy terms",
    variables: VARIABLES,
    dependencies: &[],
    default_experiment: (0.0, 1800.0, 0.01),
    build,
};

/// Where the braking demand comes from.
enum DemandMode {
    /// A drive cycle followed by the SPEC §4 driver.
    Cycle { cycle: Cycle, driver: Driver },
    /// The SPEC §7 hard stop.
    Stop { demand: ScriptedStop, spec: StopSpec },
    /// The host's `braking_demand_nm`.
    External,
}

/// The running plant.
pub struct PlantSim {
    plant: Plant,
    state: PlantState,
    dt_s: f64,
    per_control: u64,
    control_dt_s: f64,
    start_s: f64,
    start_position_m: f64,
    steps: u64,
    mode: DemandMode,
    demand: DemandSample,
    braking: bool,
    metrics: Metrics,
    stop: Option<StopTracker>,
    context: RunContext,
    last: Option<StepOutputs>,
    road: i32,
}

fn build(values: &Values, start_time_s: f64) -> Result<Box<dyn Simulator>, String> {
    Ok(Box::new(PlantSim::new(values, start_time_s)?))
}

impl PlantSim {
    /// Builds the car, its state and the demand source from the parameters.
    pub fn new(values: &Values, start_time_s: f64) -> Result<Self, String> {
        let r = |v: V| values.real[v as usize];
        let b = |v: V| values.boolean[v as usize];
        let mut car = vehicle(&values.str(vr(V::VehicleFile)))?;
        if b(V::NoAbs) {
            car.brakes.abs_enabled = false;
        }
        let road_n = values.integer[V::Road as usize];
        let settings = SimSettings {
            plant_dt_s: r(V::PlantStep),
            control_dt_s: r(V::ControlPeriod),
            record_dt_s: r(V::ControlPeriod),
            soc0: r(V::Soc0),
            road: road(road_n, "road")?,
            record: false,
            ..SimSettings::default()
        };
        let (per_control, _) = settings.validate().map_err(|e| e.to_string())?;
        let plant = Plant::new(&car, settings.road).map_err(|e| e.to_string())?;
        let top = car.top_speed_mps() * (1.0 + 1e-9);
        let (mode, v0, stop_spec) = match values.str(vr(V::Demand)).trim() {
            "cycle" => {
                let cycle = Cycle::load(&values.str(vr(V::Cycle))).map_err(|e| format!("cycle: {e}"))?;
                if cycle.max_speed_mps() > top {
                    return Err(format!("cycle {} is faster than the car's top speed", cycle.name()));
                }
                let v0 = cycle.speed_at(start_time_s);
                let driver = Driver::new(&VehicleModel::of(&plant), settings.driver);
                (DemandMode::Cycle { cycle, driver }, v0, None)
            }
            "stop" => {
                let spec = StopSpec {
                    from_kmh: r(V::StopFromKmh),
                    intensity: r(V::StopIntensity),
                    ramp_s: r(V::StopRamp),
                    onset_s: r(V::StopOnset),
                    hold_deceleration: b(V::StopHoldDeceleration),
                };
                spec.validate().map_err(|e| format!("stop: {e}"))?;
                let v0 = brakeblend::units::kmh_to_mps(spec.from_kmh);
                if v0 > top {
                    return Err(format!("stop_from_kmh {} is above the car's top speed", spec.from_kmh));
                }
                let demand = ScriptedStop::new(&spec, &plant, start_time_s);
                (DemandMode::Stop { demand, spec }, v0, Some(spec))
            }
            "external" => {
                let v0 = r(V::V0);
                if !(v0.is_finite() && (0.0..=top).contains(&v0)) {
                    return Err(format!("v0_mps = {v0}: must be in [0, the car's top speed]"));
                }
                (DemandMode::External, v0, None)
            }
            other => return Err(format!("demand = {other:?}: must be cycle, stop or external")),
        };
        let mut state = plant.rolling_state(v0, settings.soc0);
        state.time_s = start_time_s;
        let metrics = Metrics::new(&plant, &state);
        let context = RunContext {
            strategy: String::new(),
            scenario: None,
            cycle: String::new(),
            road: settings.road.name().to_string(),
            stop: None,
            faults: Vec::new(),
            braking_quality: BrakingQuality::default(),
            controller: None,
            drive_quality: None,
            cycle_braking_demand_kj: 0.0,
            provenance: Provenance::new(
                plant.config(),
                plant.config(),
                settings.road,
                &settings,
                stop_spec.as_ref(),
            ),
            timing: Timing::default(),
        };
        let mut sim = Self {
            stop: stop_spec.map(|_| StopTracker::new(v0)),
            plant,
            start_position_m: state.position_m,
            state,
            dt_s: settings.plant_dt_s,
            per_control: per_control as u64,
            control_dt_s: settings.plant_dt_s * per_control as f64,
            start_s: start_time_s,
            steps: 0,
            mode,
            demand: DemandSample::default(),
            braking: false,
            metrics,
            context,
            last: None,
            road: road_n,
        };
        sim.sample_demand();
        Ok(sim)
    }

    /// The demand at the control instant the plant has reached (the native loop's order:
    /// demand from the true speed, then the stop's brake onset).
    fn sample_demand(&mut self) {
        let k = self.steps / self.per_control;
        // The native loop's clock: t_start + k·Δt_control.
        let t = self.start_s + k as f64 * self.control_dt_s;
        let v = self.state.v_mps;
        let d = match &mut self.mode {
            DemandMode::Cycle { cycle, driver } => {
                let d = driver.demand(cycle, t, v, self.control_dt_s);
                DemandSample {
                    target_mps: d.target_mps,
                    force_n: d.force_n,
                    brake_torque_nm: d.brake_torque_nm,
                    braking_onset: d.brake_torque_nm > 0.0,
                }
            }
            DemandMode::Stop { demand, .. } => demand.demand(t, v, self.control_dt_s),
            DemandMode::External => return,
        };
        self.braking = d.brake_torque_nm > 0.0;
        if d.braking_onset {
            if let Some(st) = self.stop.as_mut() {
                st.brake_onset(&self.state);
            }
        }
        self.demand = d;
    }

    /// The native run's summary figures so far.
    pub fn summary(&self) -> Summary {
        self.metrics.finish(&self.plant, &self.state, self.context.clone())
    }
}

impl Simulator for PlantSim {
    fn do_step(&mut self, values: &Values, _t_s: f64, h_s: f64) -> Result<(), String> {
        let n = (h_s / self.dt_s).round();
        if n < 1.0 || (n * self.dt_s - h_s).abs() > 1e-9 * h_s.max(self.dt_s) {
            return Err(format!(
                "communication step {h_s} s is not a whole multiple of plant_step_s = {} s",
                self.dt_s
            ));
        }
        let road_n = values.integer[V::Road as usize];
        if road_n != self.road {
            self.plant.set_road(road(road_n, "road")?);
            self.road = road_n;
        }
        let r = |v: V| values.real[v as usize];
        let cmd = ActuatorCommand {
            motor_torque_nm: r(V::MotorCmd),
            friction_front_nm: r(V::FrictionFrontCmd),
            friction_rear_nm: values.boolean[V::RearByWire as usize].then(|| r(V::FrictionRearCmd)),
        };
        if let DemandMode::External = self.mode {
            let d = r(V::BrakingDemand);
            self.braking = d > 0.0;
            self.demand = DemandSample {
                target_mps: 0.0,
                force_n: 0.0,
                brake_torque_nm: d,
                braking_onset: d > 0.0,
            };
        }
        for _ in 0..n as u64 {
            let p = &self.plant;
            let s = &mut self.state;
            let (kin_before, v_before, x_before) = (p.kinetic_energy(s), s.v_mps, s.position_m);
            let o = p.step(s, &cmd, self.dt_s);
            self.steps += 1;
            // Time from the step counter, as the native loop.
            s.time_s = self.start_s + self.steps as f64 * self.dt_s;
            let kin_after = p.kinetic_energy(s);
            let slip_limit = p.slip_limit();
            self.metrics
                .plant_step(&o, s, kin_before, kin_after, self.braking, slip_limit, self.dt_s);
            if let Some(st) = self.stop.as_mut() {
                st.plant_step(v_before, x_before, s, &o, slip_limit, self.dt_s);
            }
            self.last = Some(o);
            if self.steps.is_multiple_of(self.per_control) {
                self.sample_demand();
            }
        }
        Ok(())
    }

    fn write_outputs(&mut self, values: &mut Values) {
        let s = &self.state;
        let p = &self.plant;
        let f = p.measure(s, self.control_dt_s, self.demand.brake_torque_nm);
        let sum = self.summary();
        let e = &sum.energy_kj;
        let (voltage, current, slip) = match &self.last {
            Some(o) => (o.battery_voltage_v, o.battery_current_a, o.slip),
            None => (f.battery_ocv_v, 0.0, [0.0, 0.0]),
        };
        let stop = self.stop.as_ref().map(|st| {
            let (from, z, name) = match &self.mode {
                DemandMode::Stop { spec, .. } => (spec.from_kmh, spec.intensity, spec.demand_name()),
                _ => (0.0, 0.0, ""),
            };
            st.finish(s, self.start_s, from, z, name)
        });
        let r = &mut values.real;
        let mut set = |v: V, x: f64| r[v as usize] = x;
        set(V::VMps, f.v_mps);
        set(V::OmegaFront, f.omega_front);
        set(V::OmegaRear, f.omega_rear);
        set(V::MotorSpeed, s.omega_front * p.gear_ratio);
        set(V::Soc, f.soc);
        set(V::ChargeCurrentLimit, f.charge_current_limit_a);
        set(V::ChargePowerLimit, f.charge_power_limit_w);
        set(V::BatteryOcv, f.battery_ocv_v);
        set(V::BatteryVoltage, voltage);
        set(V::BatteryCurrent, current);
        set(V::BatteryTemperature, f.battery_temperature_c);
        set(V::MotorTorque, f.motor_torque_nm);
        set(V::FrictionFront, s.friction_front_nm);
        set(V::FrictionRear, s.friction_rear_nm);
        set(V::SlipFront, slip[0]);
        set(V::SlipRear, slip[1]);
        set(V::SlipLimit, f.slip_limit);
        set(V::Position, s.position_m);
        set(V::DemandNm, self.demand.brake_torque_nm);
        set(V::DriveForce, self.demand.force_n);
        set(V::TargetSpeed, self.demand.target_mps);
        set(V::RegenBattery, e.regen_battery);
        set(V::BrakingTotal, e.braking_total);
        set(V::FrictionFrontEnergy, e.friction_front);
        set(V::FrictionRearEnergy, e.friction_rear);
        set(V::MotorBraking, e.motor_braking);
        set(V::BatteryNet, e.battery_net);
        set(V::RecoveryRate, sum.recovery_rate);
        set(V::Distance, s.position_m - self.start_position_m);
        set(V::EnergyResidual, sum.energy_balance_residual_kj);
        set(
            V::StoppingDistance,
            stop.as_ref().map_or(0.0, |m| m.stopping_distance_m),
        );
        set(V::TimeToStop, stop.as_ref().map_or(0.0, |m| m.time_to_stop_s));
        let b = &mut values.boolean;
        b[V::AbsFront as usize] = f.abs_active[0];
        b[V::AbsRear as usize] = f.abs_active[1];
        b[V::Braking as usize] = self.braking;
        b[V::Stopped as usize] = stop.as_ref().is_some_and(|m| m.stopped);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_consistent() {
        crate::variables::check_table(VARIABLES).unwrap();
        assert_eq!(VARIABLES.len(), V::TimeToStop as usize + 1);
        // The driver's defaults are the native loop's.
        let v = Values::start(VARIABLES);
        let d = SimSettings::default();
        assert_eq!(v.real[V::PlantStep as usize], d.plant_dt_s);
        assert_eq!(v.real[V::ControlPeriod as usize], d.control_dt_s);
        assert_eq!(v.real[V::Soc0 as usize], d.soc0);
        let s = StopSpec::default();
        assert_eq!(v.real[V::StopFromKmh as usize], s.from_kmh);
        assert_eq!(v.real[V::StopIntensity as usize], s.intensity);
        assert_eq!(v.real[V::StopRamp as usize], s.ramp_s);
        assert_eq!(v.real[V::StopOnset as usize], s.onset_s);
        assert_eq!(v.boolean[V::StopHoldDeceleration as usize], s.hold_deceleration);
    }
}
