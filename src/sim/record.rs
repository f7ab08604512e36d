//! The closed loop's observers: the decimated time series ([`Sample`]), the hard-stop
//! figures ([`StopTracker`], SPEC §6 / ECE R13-H) and what each injected fault did
//! ([`FaultTracker`]). They read the plant's step outputs; none of them acts on the loop.

use crate::metrics::{FaultReport, Metrics, StopMetrics};
use crate::plant::tire::SLIP_SPEED_FLOOR_MPS;
use crate::plant::{ActuatorCommand, PlantState, StepOutputs};
use crate::supervisor::Detection;
use crate::units::mps_to_kmh;
use serde::Serialize;

/// Defines [`Sample`] and the field-wise map used to round it for CSV output.
macro_rules! sample {
    ($($(#[doc = $doc:expr])* $name:ident),* $(,)?) => {
        /// One recorded sample; every column's unit is in its name (slips, SOC and flags are
        /// dimensionless).
        #[derive(Debug, Clone, Copy, Serialize)]
        pub struct Sample {
            $($(#[doc = $doc])* pub $name: f64,)*
        }

        impl Sample {
            /// The column names, in order (the CSV header).
            pub const FIELDS: [&'static str; SAMPLE_FIELDS] = [$(stringify!($name)),*];

            /// The sample with `f` applied to every field.
            pub fn map(&self, f: impl Fn(f64) -> f64) -> Sample {
                Sample { $($name: f(self.$name),)* }
            }

            /// The sample of `values`, in the order of [`Sample::FIELDS`].
            pub fn from_values(values: &[f64; SAMPLE_FIELDS]) -> Sample {
                let mut it = values.iter().copied();
                Sample { $($name: it.next().unwrap_or(f64::NAN),)* }
            }

            /// The values in the order of [`Sample::FIELDS`].
            pub fn values(&self) -> [f64; SAMPLE_FIELDS] {
                [$(self.$name),*]
            }
        }

        /// The number of columns of a [`Sample`].
        pub const SAMPLE_FIELDS: usize = [$(stringify!($name)),*].len();
    };
}

sample! {
    #[doc = "Time, s."]
    time_s,
    #[doc = "Target speed of the demand source, km/h (a stop's: v₀ before onset, 0 after)."]
    target_speed_kmh,
    #[doc = "Vehicle speed v, km/h."]
    speed_kmh,
    #[doc = "Vehicle acceleration v̇ over the step, m/s²."]
    accel_mps2,
    #[doc = "Distance travelled, m."]
    position_m,
    #[doc = "Front wheel speed ω₁, rad/s."]
    omega_front_radps,
    #[doc = "Rear wheel speed ω₂, rad/s."]
    omega_rear_radps,
    #[doc = "Front slip s₁ (SPEC §2), dimensionless."]
    slip_front,
    #[doc = "Rear slip s₂, dimensionless."]
    slip_rear,
    #[doc = "Total braking demand T_total at the wheels, N·m."]
    demand_nm,
    #[doc = "Motor torque command (after the ABS handover), N·m, < 0 generating."]
    motor_cmd_nm,
    #[doc = "Actual motor torque T_m, N·m, < 0 generating."]
    motor_torque_nm,
    #[doc = "Motor torque at the wheels T_m,wheel, N·m."]
    motor_wheel_torque_nm,
    #[doc = "Lower motor torque bound (envelope and battery) this step, N·m."]
    motor_torque_min_nm,
    #[doc = "Front friction command, N·m."]
    friction_front_cmd_nm,
    #[doc = "Front friction torque applied (after lag and ABS), N·m."]
    friction_front_nm,
    #[doc = "Rear friction torque applied, N·m."]
    friction_rear_nm,
    #[doc = "Front longitudinal tyre force, N (< 0 braking)."]
    tire_force_front_n,
    #[doc = "Rear longitudinal tyre force, N (< 0 braking)."]
    tire_force_rear_n,
    #[doc = "Front normal force F_z1, N."]
    normal_force_front_n,
    #[doc = "Rear normal force F_z2, N."]
    normal_force_rear_n,
    #[doc = "Motor speed ω_m, rad/s."]
    motor_speed_radps,
    #[doc = "Motor power at the front wheels T_m,wheel·ω̄₁, kW (< 0 regenerating)."]
    motor_wheel_power_kw,
    #[doc = "Front friction braking power T_f1·ω̄₁, kW ≥ 0."]
    friction_front_power_kw,
    #[doc = "Rear friction braking power T_f2·ω̄₂, kW ≥ 0."]
    friction_rear_power_kw,
    #[doc = "Electrical power at the battery terminals, kW (< 0 charging)."]
    electrical_power_kw,
    #[doc = "Battery current, A (< 0 charging)."]
    battery_current_a,
    #[doc = "Battery terminal voltage, V."]
    battery_voltage_v,
    #[doc = "Effective charge-current limit, A."]
    charge_limit_a,
    #[doc = "State of charge, fraction."]
    soc,
    #[doc = "Cumulative E_reg (battery charging while braking, eq. 30) since the start, kJ."]
    regen_energy_kj,
    #[doc = "Cumulative friction braking energy E_μf + E_μr since the start, kJ."]
    friction_energy_kj,
    #[doc = "Cumulative net battery energy ∫P_e dt since the start, kJ (> 0 discharged)."]
    battery_net_energy_kj,
    #[doc = "1 while ABS modulates the front axle, else 0."]
    abs_front,
    #[doc = "1 while ABS modulates the rear axle, else 0."]
    abs_rear,
}

impl Sample {
    /// The sample after a plant step: state `s`, step outputs `o`, the command `cmd` held
    /// over the step, the demand's target `target_mps` and braking demand `demand_nm`, and the
    /// running energies of `metrics`.
    pub fn new(
        s: &PlantState,
        o: &StepOutputs,
        cmd: &ActuatorCommand,
        target_mps: f64,
        demand_nm: f64,
        metrics: &Metrics,
    ) -> Self {
        let e = metrics.running_energies_kj();
        Sample {
            time_s: s.time_s,
            target_speed_kmh: mps_to_kmh(target_mps),
            speed_kmh: mps_to_kmh(s.v_mps),
            accel_mps2: o.accel_mps2,
            position_m: s.position_m,
            omega_front_radps: s.omega_front,
            omega_rear_radps: s.omega_rear,
            slip_front: o.slip[0],
            slip_rear: o.slip[1],
            demand_nm,
            motor_cmd_nm: cmd.motor_torque_nm,
            motor_torque_nm: o.motor_torque_nm,
            motor_wheel_torque_nm: o.motor_wheel_torque_nm,
            motor_torque_min_nm: o.motor_torque_min_nm,
            friction_front_cmd_nm: cmd.friction_front_nm,
            friction_front_nm: o.friction_front_nm,
            friction_rear_nm: o.friction_rear_nm,
            tire_force_front_n: o.tire_force_n[0],
            tire_force_rear_n: o.tire_force_n[1],
            normal_force_front_n: o.normal_force_n[0],
            normal_force_rear_n: o.normal_force_n[1],
            motor_speed_radps: o.motor_speed_radps,
            motor_wheel_power_kw: o.power_motor_wheel_w / 1000.0,
            friction_front_power_kw: o.power_friction_front_w / 1000.0,
            friction_rear_power_kw: o.power_friction_rear_w / 1000.0,
            electrical_power_kw: o.electrical_power_w / 1000.0,
            battery_current_a: o.battery_current_a,
            battery_voltage_v: o.battery_voltage_v,
            charge_limit_a: o.charge_limit_a,
            soc: s.soc,
            regen_energy_kj: e.regen_battery_kj,
            friction_energy_kj: e.friction_kj,
            battery_net_energy_kj: e.battery_net_kj,
            abs_front: if o.abs_active[0] { 1.0 } else { 0.0 },
            abs_rear: if o.abs_active[1] { 1.0 } else { 0.0 },
        }
    }
}

/// Fraction of the motor torque at the moment the slip passed −s_max below which regen counts
/// as withdrawn (with [`WITHDRAWN_FLOOR_NM`]).
pub const WITHDRAWN_FRACTION: f64 = 0.05;
/// Motor torque magnitude below which regen always counts as withdrawn, N·m.
pub const WITHDRAWN_FLOOR_NM: f64 = 1.0;

/// Tracks the hard-stop figures (SPEC §6, ECE R13-H) step by step.
#[derive(Debug, Clone)]
pub struct StopTracker {
    /// Start speed v₀, m/s.
    v0_mps: f64,
    onset: Option<(f64, f64)>,
    /// Positions where v crossed 0.8·v₀ and 0.1·v₀, m (interpolated within the step).
    at_08: Option<f64>,
    at_01: Option<f64>,
    stopped: Option<(f64, f64)>,
    /// (time, |T_m|) when the front slip first passed −s_max with regen on.
    slip_passed: Option<(f64, f64)>,
    withdrawn_at: Option<f64>,
    abs_active_s: f64,
}

impl StopTracker {
    /// A tracker for a stop from `v0_mps`.
    pub fn new(v0_mps: f64) -> Self {
        Self {
            v0_mps,
            onset: None,
            at_08: None,
            at_01: None,
            stopped: None,
            slip_passed: None,
            withdrawn_at: None,
            abs_active_s: 0.0,
        }
    }

    /// Brake onset at (time, position) of state `s`, once.
    pub fn brake_onset(&mut self, s: &PlantState) {
        if self.onset.is_none() {
            self.onset = Some((s.time_s, s.position_m));
        }
    }

    /// Whether the car has come to a standstill.
    pub fn stopped(&self) -> bool {
        self.stopped.is_some()
    }

    /// One plant step from speed `v_before` and position `x_before` to state `s` with outputs
    /// `o`, on a road with slip limit `slip_limit` and step `dt` s.
    pub fn plant_step(
        &mut self,
        v_before: f64,
        x_before: f64,
        s: &PlantState,
        o: &StepOutputs,
        slip_limit: f64,
        dt: f64,
    ) {
        if o.abs_active[0] || o.abs_active[1] {
            self.abs_active_s += dt;
        }
        if s.v_mps > SLIP_SPEED_FLOOR_MPS {
            if self.slip_passed.is_none() && o.slip[0] < -slip_limit {
                self.slip_passed = Some((s.time_s, -o.motor_torque_nm));
            }
            if let (Some((t_a, m_a)), None) = (self.slip_passed, self.withdrawn_at) {
                if -o.motor_torque_nm <= (WITHDRAWN_FRACTION * m_a).max(WITHDRAWN_FLOOR_NM) {
                    self.withdrawn_at = Some(s.time_s - t_a);
                }
            }
        }
        if self.onset.is_none() {
            return;
        }
        let v0 = self.v0_mps;
        // ECE R13-H crossings, interpolated linearly in v² within the step (exact for its
        // constant deceleration: x − x₀ ∝ v₀² − v²).
        let crossing = |vc: f64| {
            let w = (v_before * v_before - vc * vc) / (v_before * v_before - s.v_mps * s.v_mps);
            x_before + w.clamp(0.0, 1.0) * (s.position_m - x_before)
        };
        if self.at_08.is_none() && s.v_mps <= 0.8 * v0 && v_before > 0.8 * v0 {
            self.at_08 = Some(crossing(0.8 * v0));
        }
        if self.at_01.is_none() && s.v_mps <= 0.1 * v0 && v_before > 0.1 * v0 {
            self.at_01 = Some(crossing(0.1 * v0));
        }
        if self.stopped.is_none() && s.v_mps <= 0.0 && v_before > 0.0 {
            self.stopped = Some((s.time_s, s.position_m));
        }
    }

    /// The stop's figures at the end of the run (final state `s`, run started at `t_start_s`),
    /// for the stop `from_kmh`, `intensity` with demand generation `demand`.
    pub fn finish(&self, s: &PlantState, t_start_s: f64, from_kmh: f64, intensity: f64, demand: &str) -> StopMetrics {
        let v0 = self.v0_mps;
        let (t_on, x_on) = self.onset.unwrap_or((s.time_s, s.position_m));
        let (t_stop, x_stop) = self.stopped.unwrap_or((s.time_s, s.position_m));
        let mfdd = match (self.at_08, self.at_01) {
            (Some(x8), Some(x1)) if x1 > x8 => ((0.8 * v0).powi(2) - (0.1 * v0).powi(2)) / (2.0 * (x1 - x8)),
            _ => 0.0,
        };
        StopMetrics {
            from_kmh,
            intensity,
            demand: demand.to_string(),
            brake_onset_s: t_on - t_start_s,
            stopping_distance_m: x_stop - x_on,
            time_to_stop_s: t_stop - t_on,
            mfdd_mps2: mfdd,
            stopped: self.stopped.is_some(),
            // Never withdrawn: it lasted at least until the end of the run.
            regen_withdrawal_s: self
                .slip_passed
                .map(|(t_a, _)| self.withdrawn_at.unwrap_or(s.time_s - t_a)),
            abs_active_s: self.abs_active_s,
            adhesion_limited_distance_m: None,
        }
    }
}

/// Braking demand above which a shortfall is counted, N·m (below it the delivered torque is
/// within the actuators' resolution of nothing).
pub const SHORTFALL_MIN_DEMAND_NM: f64 = 50.0;
/// Speed above which a shortfall is counted, m/s: the top of the regen fade band (SPEC §8).
/// Below it every stop, with or without a fault, hands the motor's last share to the lagging
/// friction brakes; counting it would charge that to the fault (the fault sweep,
/// `brakeblend faults`, uses the same floor and compares with the fault-free stop).
pub const SHORTFALL_MIN_SPEED_MPS: f64 = 3.0;
/// Share of the demand below which the delivered braking torque counts as short, fraction.
pub const SHORTFALL_THRESHOLD: f64 = 0.95;
/// Window after a fault's onset within which braking must be back for good, s.
pub const RECOVERY_WINDOW_S: f64 = 5.0;

/// Whether a detection with `reason` (the supervisor's wording) can be the ECU seeing a fault
/// of `kind`: motor faults the torque check, the battery the BMS check, a wheel sensor its
/// axle's checks, the speed estimate the plausibility checks, a NaN the non-finite check, a
/// starved controller its fallbacks.
pub fn explains(kind: &crate::fault::FaultKind, reason: &str) -> bool {
    use crate::fault::{Axle, FaultKind::*, Signal};
    let axle = |a: &Axle| match a {
        Axle::Front => "front",
        Axle::Rear => "rear",
    };
    match kind {
        MotorUnavailable | MotorCapped { .. } => reason.starts_with("motor torque"),
        ChargeRefused => reason.starts_with("battery"),
        WheelSpeedStuck { axle: a } | WheelSpeedBias { axle: a, .. } | WheelSpeedNoise { axle: a, .. } => {
            reason.starts_with(axle(a)) || reason.contains("both wheel speeds")
        }
        SpeedEstimateFactor { .. } => reason.contains("implausible"),
        NmpcBudgetExhausted => reason.starts_with("controller fell back"),
        SensorNan { signal } => {
            reason.starts_with("non-finite")
                && match signal {
                    Signal::VehicleSpeed => reason.contains("vehicle speed"),
                    Signal::WheelFront => reason.contains("front wheel"),
                    Signal::WheelRear => reason.contains("rear wheel"),
                }
        }
    }
}

/// What each injected fault did to the braking (`summary.json` `faults`).
#[derive(Debug, Clone)]
pub struct FaultTracker {
    reports: Vec<FaultReport>,
}

impl FaultTracker {
    /// One report per scheduled fault.
    pub fn new(faults: &[crate::fault::Fault]) -> Self {
        Self {
            reports: faults.iter().map(|f| FaultReport::new(*f)).collect(),
        }
    }

    /// One plant step with braking demand `demand_nm` (N·m at the wheels) at run time
    /// `since_start_s`, speed `v_mps`, outputs `o`, step `dt` s: the shortfall of the delivered
    /// braking torque while the car moves and the road is not the limit (ABS idle).
    pub fn plant_step(&mut self, demand_nm: f64, since_start_s: f64, v_mps: f64, o: &StepOutputs, dt: f64) {
        if !(demand_nm > SHORTFALL_MIN_DEMAND_NM
            && v_mps > SHORTFALL_MIN_SPEED_MPS
            && !(o.abs_active[0] || o.abs_active[1]))
        {
            return;
        }
        let delivered = o.friction_front_nm + o.friction_rear_nm + (-o.motor_wheel_torque_nm).max(0.0);
        for r in self.reports.iter_mut().filter(|r| since_start_s >= r.fault.at_s) {
            r.max_shortfall_nm = r.max_shortfall_nm.max(demand_nm - delivered);
            if delivered < SHORTFALL_THRESHOLD * demand_nm {
                r.shortfall_s += dt;
                let after = since_start_s - r.fault.at_s;
                if after <= RECOVERY_WINDOW_S {
                    r.recovered_after_s = r.recovered_after_s.max(after);
                }
            }
        }
    }

    /// The reports, each with the first of the ECU's `detections` at or after its onset that
    /// the fault explains ([`explains`]; run started at `t_start_s`), so that with several
    /// faults each is credited with its own detection.
    pub fn finish(mut self, detections: &[Detection], t_start_s: f64) -> Vec<FaultReport> {
        for r in &mut self.reports {
            if let Some(d) = detections
                .iter()
                .find(|d| d.at_s - t_start_s >= r.fault.at_s - 1e-9 && explains(&r.fault.kind, &d.reason))
            {
                r.detected_at_s = Some(d.at_s - t_start_s);
                r.detection = Some(d.reason.clone());
            }
        }
        self.reports
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::{Axle, Fault, FaultKind, Signal};

    /// The time series' power columns are the plant's outputs in kW (W / 1000), and its
    /// speeds in km/h.
    #[test]
    fn a_sample_reports_powers_in_kilowatts() {
        let cfg = crate::config::VehicleConfig::default();
        let plant = crate::plant::Plant::new(&cfg, crate::config::Road::Dry).unwrap();
        let s = plant.rolling_state(10.0, 0.5);
        let o = StepOutputs {
            power_motor_wheel_w: -1500.0,
            power_friction_front_w: 2500.0,
            power_friction_rear_w: 3500.0,
            electrical_power_w: -4500.0,
            ..StepOutputs::default()
        };
        let metrics = Metrics::new(&plant, &s);
        let x = Sample::new(&s, &o, &ActuatorCommand::default(), 5.0, 0.0, &metrics);
        assert_eq!(
            (
                x.motor_wheel_power_kw,
                x.friction_front_power_kw,
                x.friction_rear_power_kw,
                x.electrical_power_kw
            ),
            (-1.5, 2.5, 3.5, -4.5)
        );
        assert!(
            (x.speed_kmh - 36.0).abs() < 1e-12 && (x.target_speed_kmh - 18.0).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn each_fault_is_credited_with_its_own_detection() {
        // A battery fault at 1 s and a motor fault at 2 s; the ECU sees the battery at 1.0 s
        // and the motor at 2.02 s. The motor fault must not be credited with the battery's
        // detection (the first after its onset in time order was "battery" before).
        let faults = [
            Fault {
                at_s: 1.0,
                kind: FaultKind::ChargeRefused,
            },
            Fault {
                at_s: 2.0,
                kind: FaultKind::MotorUnavailable,
            },
        ];
        let detections = vec![
            Detection {
                at_s: 1.0,
                reason: "battery accepts no charge (BMS charge limit 0 below full)".into(),
            },
            Detection {
                at_s: 2.5,
                reason: "battery accepts no charge again".into(),
            },
            Detection {
                at_s: 2.02,
                reason: "motor torque not achieved (commanded vs measured)".into(),
            },
        ];
        let r = FaultTracker::new(&faults).finish(&detections, 0.0);
        assert_eq!(r[0].detected_at_s, Some(1.0));
        assert_eq!(r[1].detected_at_s, Some(2.02));
        assert!(r[1].detection.as_deref().unwrap().starts_with("motor"));
    }

    /// The README's memory figure for a recorded run: a sample is 35 f64 columns.
    #[test]
    fn a_sample_is_280_bytes() {
        assert_eq!(std::mem::size_of::<Sample>(), 280);
    }

    #[test]
    fn sensor_faults_are_explained_by_their_axle_and_signal() {
        let front = FaultKind::WheelSpeedNoise {
            axle: Axle::Front,
            std_radps: 1.0,
            seed: 1,
        };
        assert!(explains(&front, "front wheel-speed sensor noisy"));
        assert!(!explains(&front, "rear wheel-speed sensor noisy"));
        assert!(explains(
            &front,
            "vehicle speed estimate implausible against both wheel speeds"
        ));
        let nan = FaultKind::SensorNan {
            signal: Signal::WheelRear,
        };
        assert!(explains(&nan, "non-finite rear wheel speed measurement"));
        assert!(!explains(&nan, "non-finite front wheel speed measurement"));
        assert!(!explains(
            &FaultKind::ChargeRefused,
            "motor torque not achieved (commanded vs measured)"
        ));
    }
}
