//! Brake-blending strategies behind one trait (SPEC §5).
//!
//! Every control period Δt a strategy gets the measured state and the driver's total braking
//! demand T_total (a wheel torque magnitude, N·m) and returns the motor command T_m ≤ 0 and
//! the front friction command T_f1 ≥ 0; the rear follows by β (eq. 9). In wheel-torque terms
//! (eq. 10–11): T_f1 = β·(T_total − |T_m,wheel|).

pub mod friction;
pub mod nmpc;
pub mod parallel;
pub mod series;

use crate::config::Calibration;
use crate::error::{Error, Result};
use crate::plant::Plant;
use serde::{Deserialize, Serialize};

/// What a strategy knows each control period: measurements, BMS limits and the demand.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StrategyInput {
    /// Time, s.
    pub time_s: f64,
    /// Control period Δt, s.
    pub dt_s: f64,
    /// Vehicle speed estimate v, m/s.
    pub v_mps: f64,
    /// Measured front wheel speed ω₁, rad/s.
    pub omega_front: f64,
    /// Measured rear wheel speed ω₂, rad/s.
    pub omega_rear: f64,
    /// Battery state of charge, fraction.
    pub soc: f64,
    /// BMS charge-current limit I_max (table and V_max), A ≥ 0.
    pub charge_current_limit_a: f64,
    /// BMS charge-power limit at the terminals, W ≥ 0.
    pub charge_power_limit_w: f64,
    /// Battery open-circuit voltage, V.
    pub battery_ocv_v: f64,
    /// Measured (actual) motor torque, N·m.
    pub motor_torque_nm: f64,
    /// Slip limit s_max of the road (magnitude).
    pub slip_limit: f64,
    /// Total braking demand T_total ≥ 0 at the wheels, N·m (0 when not braking).
    pub demand_nm: f64,
}

/// A strategy's answer: the blending of T_total between motor and friction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakeCommand {
    /// Motor torque command T_m ≤ 0, N·m (motor shaft).
    pub motor_torque_nm: f64,
    /// Front friction torque command T_f1 ≥ 0, N·m; the rear gets T_f1·(1 − β)/β.
    pub friction_front_nm: f64,
}

/// A brake-blending strategy. Implementations keep their own workspace (allocated once).
pub trait Strategy: Send {
    /// Name as on the command line.
    fn name(&self) -> &'static str;
    /// The blending for this control period.
    fn command(&mut self, input: &StrategyInput) -> BrakeCommand;
    /// Controller statistics for `summary.json` (`controller` section), if any.
    fn stats(&self) -> Option<serde_json::Value> {
        None
    }
    /// How many times the strategy fell back to a safe command (an optimiser that failed or
    /// ran out of budget); 0 for rule-based strategies.
    fn fallbacks(&self) -> u64 {
        0
    }
    /// Fault injection: from now on every solve runs out of its budget (optimisers only).
    fn set_budget_exhausted(&mut self, _exhausted: bool) {}
}

/// The strategies the CLI knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum StrategyKind {
    /// No regeneration: a conventional car.
    Friction,
    /// Regen as a fixed share of the demand, no coordination (SPEC §5).
    Parallel,
    /// Motor first up to every limit, friction makes up the rest (SPEC §5).
    Series,
    /// The paper's nonlinear MPC (SPEC §5.1), default settings unless given a spec.
    Nmpc,
}

impl StrategyKind {
    pub const ALL: [StrategyKind; 4] = [
        StrategyKind::Friction,
        StrategyKind::Parallel,
        StrategyKind::Series,
        StrategyKind::Nmpc,
    ];
    /// The rule-based baselines.
    pub const BASELINES: [StrategyKind; 3] = [StrategyKind::Friction, StrategyKind::Parallel, StrategyKind::Series];

    pub fn name(self) -> &'static str {
        match self {
            StrategyKind::Friction => "friction",
            StrategyKind::Parallel => "parallel",
            StrategyKind::Series => "series",
            StrategyKind::Nmpc => "nmpc",
        }
    }

    /// Parses a name (case-insensitive).
    pub fn parse(name: &str) -> Result<Self> {
        let n = name.trim().to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|k| k.name() == n)
            .ok_or_else(|| Error::Unknown {
                what: "strategy",
                name: name.to_string(),
                known: Self::ALL.map(|k| k.name()).join(", "),
            })
    }

    /// Builds the strategy for the car `plant` models (the NMPC with default settings).
    ///
    /// # Panics
    /// Never: the default NMPC settings are valid (a unit test checks it).
    pub fn build(self, plant: &Plant) -> Box<dyn Strategy> {
        StrategySpec::new(self)
            .build(plant)
            .expect("default strategy settings are valid")
    }
}

/// A strategy and its settings (the NMPC's horizon, weights, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct StrategySpec {
    pub kind: StrategyKind,
    /// Used by `nmpc` only.
    pub nmpc: crate::optimizer::NmpcSettings,
}

impl StrategySpec {
    /// `kind` with default settings.
    pub fn new(kind: StrategyKind) -> Self {
        Self {
            kind,
            nmpc: crate::optimizer::NmpcSettings::default(),
        }
    }

    /// Builds the strategy for the car `plant` models; invalid settings are an error.
    pub fn build(&self, plant: &Plant) -> Result<Box<dyn Strategy>> {
        Ok(match self.kind {
            StrategyKind::Friction => Box::new(friction::Friction::new(plant)),
            StrategyKind::Parallel => Box::new(parallel::Parallel::new(plant)),
            StrategyKind::Series => Box::new(series::Series::new(plant)),
            StrategyKind::Nmpc => Box::new(nmpc::Nmpc::new(plant, self.nmpc.clone())?),
        })
    }
}

impl std::fmt::Display for StrategyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Low-speed regen fade shared by all strategies: 0 below `regen_fade_low_mps`, 1 above
/// `regen_fade_high_mps`, linear between (SPEC §8: 0.5 → 3 m/s).
pub fn regen_fade(cal: &Calibration, v_mps: f64) -> f64 {
    ((v_mps - cal.regen_fade_low_mps) / (cal.regen_fade_high_mps - cal.regen_fade_low_mps)).clamp(0.0, 1.0)
}

/// The ECU's model of what the motor can brake with now, shared by the rule-based strategies.
#[derive(Debug, Clone)]
pub struct RegenLimits {
    plant: Plant,
}

impl RegenLimits {
    pub fn new(plant: &Plant) -> Self {
        Self { plant: plant.clone() }
    }

    /// The car model.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Largest regenerative motor torque magnitude, N·m: envelope at ω_m = i_t·ω₁ (eq. 26),
    /// battery charge-power limit (eq. 28), times the low-speed fade.
    pub fn max_regen_motor_torque(&self, input: &StrategyInput) -> f64 {
        let p = &self.plant;
        let w_m = p.gear_ratio * input.omega_front;
        let env = p.motor.max_regen_torque(w_m);
        let battery = -p.motor.regen_torque_for_power(env, w_m, -input.charge_power_limit_w);
        env.min(battery).max(0.0) * regen_fade(&p.config().calibration, input.v_mps)
    }

    /// Motor torque magnitude whose wheel torque is `wheel_nm` (generating: i_t·|T_m|/η_g).
    pub fn motor_for_wheel(&self, wheel_nm: f64) -> f64 {
        -self.plant.motor_torque_for_wheel(-wheel_nm)
    }

    /// Wheel torque magnitude of a regenerative motor torque magnitude.
    pub fn wheel_for_motor(&self, motor_nm: f64) -> f64 {
        -self.plant.motor_wheel_torque(-motor_nm)
    }

    /// Front friction for the rest of the demand (eq. 11): β·(T_total − |T_m,wheel|), ≥ 0.
    pub fn friction_front(&self, demand_nm: f64, regen_wheel_nm: f64) -> f64 {
        self.plant.brake.front_share * (demand_nm - regen_wheel_nm).max(0.0)
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use crate::config::{Road, VehicleConfig};

    pub fn plant() -> Plant {
        Plant::new(&VehicleConfig::default(), Road::Dry).unwrap()
    }

    /// A braking input at `v` (free rolling), SOC 0.5, with `demand` N·m.
    pub fn input(p: &Plant, v: f64, demand: f64) -> StrategyInput {
        StrategyInput {
            time_s: 0.0,
            dt_s: 0.01,
            v_mps: v,
            omega_front: v / p.tire_radius_m,
            omega_rear: v / p.tire_radius_m,
            soc: 0.5,
            charge_current_limit_a: p.battery.max_charge_current(0.5),
            charge_power_limit_w: p.battery.max_charge_power(0.5),
            battery_ocv_v: p.battery.ocv(0.5),
            motor_torque_nm: 0.0,
            slip_limit: p.slip_limit(),
            demand_nm: demand,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fade_is_linear_between_its_speeds() {
        let cal = Calibration::default();
        assert_eq!(regen_fade(&cal, 0.2), 0.0);
        assert!((regen_fade(&cal, 1.75) - 0.5).abs() < 1e-12);
        assert_eq!(regen_fade(&cal, 10.0), 1.0);
    }

    #[test]
    fn regen_limit_is_the_envelope_at_speed_and_the_battery_at_high_power() {
        let p = test_support::plant();
        let lim = RegenLimits::new(&p);
        // 20 m/s → ω_m = 20/0.308·8.28 = 537.7 rad/s: envelope 150 kW/537.7 = 279.0 N·m,
        // but the battery at SOC 0.5 takes at most (OCV + I·R)·I ≈ 360 A × 398 V ≈ 143 kW.
        let mut inp = test_support::input(&p, 20.0, 3000.0);
        let t = lim.max_regen_motor_torque(&inp);
        let w_m = 20.0 / 0.308 * 8.28;
        let p_e = p.motor.electrical_power(-t, w_m);
        assert!((p_e + inp.charge_power_limit_w).abs() < 1.0, "{p_e}");
        inp.charge_power_limit_w = 1e9;
        assert!((lim.max_regen_motor_torque(&inp) - 150000.0 / w_m).abs() < 1e-9);
        inp.v_mps = 1.75;
        inp.omega_front = 1.75 / 0.308;
        assert!((lim.max_regen_motor_torque(&inp) - 0.5 * 300.0).abs() < 1e-9);
    }

    #[test]
    fn kinds_parse_and_unknown_is_an_error() {
        assert_eq!(StrategyKind::parse("Series").unwrap(), StrategyKind::Series);
        let e = StrategyKind::parse("abs").unwrap_err().to_string();
        assert!(
            e.contains("abs") && e.contains("friction, parallel, series, nmpc"),
            "{e}"
        );
    }

    #[test]
    fn every_kind_builds_with_default_settings() {
        let p = test_support::plant();
        for k in StrategyKind::ALL {
            assert_eq!(StrategySpec::new(k).build(&p).unwrap().name(), k.name());
        }
    }
}
