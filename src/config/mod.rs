//! Vehicle configuration: every parameter of SPEC §8 in validated settings structs.
//!
//! One struct per component, `Default` = the paper's Table 1 plus the documented
//! assumptions (the commented template `default_vehicle.toml`, printed by
//! `brakeblend vehicle --print-default`), `serde(default, deny_unknown_fields)` so a partial
//! file overrides the defaults key by key, and [`VehicleConfig::validate`] that names the
//! offending key. SI units throughout; a field name carries its unit.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The commented default vehicle file (the source of truth for the defaults' docs).
pub const DEFAULT_VEHICLE_TOML: &str = include_str!("default_vehicle.toml");

/// Car body, aerodynamics and road loads (SPEC §3, eq. 1–4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Body {
    /// Vehicle mass m, kg (paper Table 1: 1928).
    pub mass_kg: f64,
    /// Wheelbase l, m (2.675).
    pub wheelbase_m: f64,
    /// CG to front axle a, m (1.263); b = l − a.
    pub cg_to_front_axle_m: f64,
    /// CG height h_g, m (0.530).
    pub cg_height_m: f64,
    /// Drag coefficient C_d, – (0.29).
    pub drag_coefficient: f64,
    /// Frontal area A_F, m² (2.4).
    pub frontal_area_m2: f64,
    /// Air density ρ_a, kg/m³ (1.206).
    pub air_density_kgpm3: f64,
    /// Rolling resistance coefficient f_r, – (0.009).
    pub rolling_resistance: f64,
    /// Road grade, % (0), positive uphill.
    pub grade_pct: f64,
}

impl Default for Body {
    fn default() -> Self {
        Self {
            mass_kg: 1928.0,
            wheelbase_m: 2.675,
            cg_to_front_axle_m: 1.263,
            cg_height_m: 0.53,
            drag_coefficient: 0.29,
            frontal_area_m2: 2.4,
            air_density_kgpm3: 1.206,
            rolling_resistance: 0.009,
            grade_pct: 0.0,
        }
    }
}

impl Body {
    /// CG to rear axle b = l − a, m.
    pub fn cg_to_rear_axle_m(&self) -> f64 {
        self.wheelbase_m - self.cg_to_front_axle_m
    }
    /// Grade angle θ, rad.
    pub fn grade_rad(&self) -> f64 {
        (self.grade_pct / 100.0).atan()
    }
}

/// Wheels and tyres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Wheels {
    /// Inertia of one wheel J_w, kg·m² (1.12).
    pub wheel_inertia_kgm2: f64,
    /// Rolling radius R_t, m (0.308).
    pub tire_radius_m: f64,
}

impl Default for Wheels {
    fn default() -> Self {
        Self {
            wheel_inertia_kgm2: 1.12,
            tire_radius_m: 0.308,
        }
    }
}

/// Reduction gear between motor and front axle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Driveline {
    /// Total ratio i_t, – (8.28).
    pub gear_ratio: f64,
    /// Gear efficiency η_g in (0, 1] (0.97).
    pub efficiency: f64,
    /// Rotor inertia J_rotor, kg·m² (0.039), reflected as J_rotor·i_t².
    pub rotor_inertia_kgm2: f64,
}

impl Default for Driveline {
    fn default() -> Self {
        Self {
            gear_ratio: 8.28,
            efficiency: 0.97,
            rotor_inertia_kgm2: 0.039,
        }
    }
}

/// Hydraulic friction brakes (SPEC §3 actuators, eq. 9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Brakes {
    /// Front share β of friction torque in (0, 1] (0.7).
    pub front_share: f64,
    /// First-order lag τ_h, s (0.08).
    pub time_constant_s: f64,
    /// Rate limit of the front friction torque, N·m/s (30 000).
    pub rate_limit_nmps: f64,
    /// Largest front-axle friction torque, N·m (8000).
    pub max_front_torque_nm: f64,
    /// Anti-lock braking on (true); see `plant::abs`.
    pub abs_enabled: bool,
    /// ABS does not act on wheel deceleration below this slip magnitude (0.05).
    pub abs_min_slip: f64,
    /// ABS always releases above this slip magnitude (0.3).
    pub abs_release_slip: f64,
    /// ABS releases when the slip velocity R·ω − v falls faster than this, m/s² (15).
    pub abs_wheel_decel_mps2: f64,
    /// ABS pressure-release rate at the front axle, N·m/s (40 000).
    pub abs_release_rate_nmps: f64,
    /// ABS re-apply rate at the front axle, N·m/s (6000).
    pub abs_reapply_rate_nmps: f64,
    /// ABS works above this vehicle speed, m/s (0.5).
    pub abs_min_speed_mps: f64,
    /// ABS controller's sampling period, s (0.001): it chooses its valve phase at this rate,
    /// whatever the plant step (every plant step when the step is longer).
    pub abs_period_s: f64,
}

impl Default for Brakes {
    fn default() -> Self {
        Self {
            front_share: 0.7,
            time_constant_s: 0.08,
            rate_limit_nmps: 30000.0,
            max_front_torque_nm: 8000.0,
            abs_enabled: true,
            abs_min_slip: 0.05,
            abs_release_slip: 0.3,
            abs_wheel_decel_mps2: 15.0,
            abs_release_rate_nmps: 40000.0,
            abs_reapply_rate_nmps: 6000.0,
            abs_min_speed_mps: 0.5,
            abs_period_s: 0.001,
        }
    }
}

/// Traction motor: envelope, lag and loss model (SPEC §3, eq. 12–13).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorConfig {
    /// Peak driving torque, N·m (300).
    pub peak_torque_nm: f64,
    /// Peak driving power, W (150 000).
    pub peak_power_w: f64,
    /// Peak regenerative torque magnitude, N·m (300).
    pub regen_peak_torque_nm: f64,
    /// Peak regenerative power magnitude, W (150 000).
    pub regen_peak_power_w: f64,
    /// Top speed, rpm (12 000).
    pub max_speed_rpm: f64,
    /// Torque lag τ_m, s (0.01).
    pub time_constant_s: f64,
    /// k_c, W/(N·m)² (0.05).
    pub loss_copper_w_per_nm2: f64,
    /// k_i, W/(rad/s) (2.0).
    pub loss_iron_w_per_radps: f64,
    /// k_w, W/(rad/s)³ (5e-7).
    pub loss_windage_w_per_radps3: f64,
    /// C₀, W (150).
    pub loss_constant_w: f64,
    /// Optional bench loss map CSV (relative to the vehicle file); empty = generated.
    pub loss_map_csv: String,
    /// Torque points of the generated table (61).
    pub loss_map_torque_points: usize,
    /// Speed points of the generated table (49).
    pub loss_map_speed_points: usize,
}

impl Default for MotorConfig {
    fn default() -> Self {
        Self {
            peak_torque_nm: 300.0,
            peak_power_w: 150000.0,
            regen_peak_torque_nm: 300.0,
            regen_peak_power_w: 150000.0,
            max_speed_rpm: 12000.0,
            time_constant_s: 0.01,
            loss_copper_w_per_nm2: 0.05,
            loss_iron_w_per_radps: 2.0,
            loss_windage_w_per_radps3: 5.0e-7,
            loss_constant_w: 150.0,
            loss_map_csv: String::new(),
            loss_map_torque_points: 61,
            loss_map_speed_points: 49,
        }
    }
}

/// Traction battery: R_int model with OCV and charge-limit tables (SPEC §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BatteryConfig {
    /// Cells in series (96).
    pub cells_in_series: u32,
    /// Capacity Q, A·h (180).
    pub capacity_ah: f64,
    /// Pack internal resistance, Ω (0.1).
    pub internal_resistance_ohm: f64,
    /// OCV table SOC breakpoints, fraction.
    pub ocv_soc: Vec<f64>,
    /// OCV table cell voltages, V.
    pub ocv_cell_v: Vec<f64>,
    /// Cell voltage limit, V (4.2); V_max = cells × this.
    pub max_cell_voltage_v: f64,
    /// Discharge current limit, A (540).
    pub max_discharge_current_a: f64,
    /// Charge current limit before shaping, A (360 = 2C).
    pub max_charge_current_a: f64,
    /// Charge-limit table SOC breakpoints.
    pub charge_limit_soc: Vec<f64>,
    /// Charge-limit table temperatures, °C.
    pub charge_limit_temperature_c: Vec<f64>,
    /// Charge-limit fractions `[temperature][soc]`.
    pub charge_limit_fraction: Vec<Vec<f64>>,
    /// Pack temperature, °C (25).
    pub temperature_c: f64,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        Self {
            cells_in_series: 96,
            capacity_ah: 180.0,
            internal_resistance_ohm: 0.1,
            ocv_soc: vec![0.0, 0.035, 0.085, 0.136, 0.29, 0.45, 0.84, 0.95, 1.0],
            ocv_cell_v: vec![2.5, 3.12, 3.32, 3.42, 3.58, 3.69, 4.07, 4.11, 4.2],
            max_cell_voltage_v: 4.2,
            max_discharge_current_a: 540.0,
            max_charge_current_a: 360.0,
            charge_limit_soc: vec![0.0, 0.4, 0.7, 0.8, 0.9, 1.0],
            // 10 and 25 °C: SPEC §8; 0 and −10 °C: the cold extension documented in
            // default_vehicle.toml (20 % of the 25 °C row at 0 °C, no charge at −10 °C).
            charge_limit_temperature_c: vec![-10.0, 0.0, 10.0, 25.0],
            charge_limit_fraction: vec![
                vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                vec![0.2, 0.2, 0.16, 0.136, 0.072, 0.0],
                vec![0.5, 0.5, 0.4, 0.34, 0.18, 0.0],
                vec![1.0, 1.0, 0.8, 0.68, 0.36, 0.0],
            ],
            temperature_c: 25.0,
        }
    }
}

/// Brake-ECU calibration shared by the rule-based strategies (SPEC §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Calibration {
    /// Regen is zero below this speed, m/s (0.5).
    pub regen_fade_low_mps: f64,
    /// Regen is unfaded above this speed, m/s (3.0).
    pub regen_fade_high_mps: f64,
    /// Parallel strategy's motor share r_par of the demand (0.5).
    pub parallel_regen_share: f64,
    /// Series strategy: cut-back starts at this fraction of s_max (0.6).
    pub series_slip_threshold_fraction: f64,
    /// Series strategy: recovery rate of the cut-back factor, 1/s (2.0).
    pub series_recovery_rate_per_s: f64,
    /// Brake ECU: a withdrawal of regeneration follows the friction brakes' response (the
    /// motor keeps braking what the lagging friction has not built up yet; `ecu` module docs).
    /// Off: the strategy's split goes to the actuators as it is (true).
    pub regen_withdrawal_follows_friction: bool,
}

impl Calibration {
    /// Low-speed regen fade at `v_mps` (SPEC §8: 0.5 → 3 m/s), fraction: 0 below
    /// `regen_fade_low_mps`, 1 above `regen_fade_high_mps`, linear between.
    pub fn regen_fade(&self, v_mps: f64) -> f64 {
        ((v_mps - self.regen_fade_low_mps) / (self.regen_fade_high_mps - self.regen_fade_low_mps)).clamp(0.0, 1.0)
    }
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            regen_fade_low_mps: 0.5,
            regen_fade_high_mps: 3.0,
            parallel_regen_share: 0.5,
            series_slip_threshold_fraction: 0.6,
            series_recovery_rate_per_s: 2.0,
            regen_withdrawal_follows_friction: true,
        }
    }
}

/// Pacejka magic-formula set of one road (eq. 5) and its slip limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadConfig {
    /// Stiffness factor B.
    pub b: f64,
    /// Shape factor C.
    pub c: f64,
    /// Peak factor D.
    pub d: f64,
    /// Curvature factor E.
    pub e: f64,
    /// Slip limit s_max (magnitude) for the constraint (eq. 27) and metrics.
    pub slip_limit: f64,
}

/// Road presets. A file may give any subset of a road's keys (`[roads.wet]` with only
/// `slip_limit`): the others keep that road's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "RoadsPartial")]
pub struct Roads {
    /// Dry road (defaults B, C, D, E = 10, 1.9, 1.0, 0.97; s_max 0.15).
    pub dry: RoadConfig,
    /// Wet road (defaults 12, 2.3, 0.82, 1.0; s_max 0.08).
    pub wet: RoadConfig,
    /// Snow (defaults 5, 2.0, 0.3, 1.0; s_max 0.25).
    pub snow: RoadConfig,
    /// Ice (defaults 4, 2.0, 0.1, 1.0; s_max 0.3).
    pub ice: RoadConfig,
}

/// One road as a file may give it: any subset of the keys.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct RoadPartial {
    b: Option<f64>,
    c: Option<f64>,
    d: Option<f64>,
    e: Option<f64>,
    slip_limit: Option<f64>,
}

impl RoadPartial {
    /// `base` with the keys given here replaced.
    fn over(self, base: RoadConfig) -> RoadConfig {
        RoadConfig {
            b: self.b.unwrap_or(base.b),
            c: self.c.unwrap_or(base.c),
            d: self.d.unwrap_or(base.d),
            e: self.e.unwrap_or(base.e),
            slip_limit: self.slip_limit.unwrap_or(base.slip_limit),
        }
    }
}

/// The `[roads]` tables as a file may give them.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct RoadsPartial {
    dry: RoadPartial,
    wet: RoadPartial,
    snow: RoadPartial,
    ice: RoadPartial,
}

impl From<RoadsPartial> for Roads {
    fn from(p: RoadsPartial) -> Self {
        let d = Roads::default();
        Roads {
            dry: p.dry.over(d.dry),
            wet: p.wet.over(d.wet),
            snow: p.snow.over(d.snow),
            ice: p.ice.over(d.ice),
        }
    }
}

impl Default for Roads {
    fn default() -> Self {
        Self {
            dry: RoadConfig {
                b: 10.0,
                c: 1.9,
                d: 1.0,
                e: 0.97,
                slip_limit: 0.15,
            },
            wet: RoadConfig {
                b: 12.0,
                c: 2.3,
                d: 0.82,
                e: 1.0,
                slip_limit: 0.08,
            },
            snow: RoadConfig {
                b: 5.0,
                c: 2.0,
                d: 0.3,
                e: 1.0,
                slip_limit: 0.25,
            },
            ice: RoadConfig {
                b: 4.0,
                c: 2.0,
                d: 0.1,
                e: 1.0,
                slip_limit: 0.3,
            },
        }
    }
}

/// Road surface preset (`--road`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Road {
    /// Dry road: the set [`Roads::dry`] (peak μ ≈ 1.0).
    Dry,
    /// Wet road: the set [`Roads::wet`] (peak μ ≈ 0.82).
    Wet,
    /// Snow: the set [`Roads::snow`] (peak μ ≈ 0.3).
    Snow,
    /// Ice: the set [`Roads::ice`] (peak μ ≈ 0.1).
    Ice,
}

impl Road {
    /// All presets, in order.
    pub const ALL: [Road; 4] = [Road::Dry, Road::Wet, Road::Snow, Road::Ice];
    /// Lower-case name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Road::Dry => "dry",
            Road::Wet => "wet",
            Road::Snow => "snow",
            Road::Ice => "ice",
        }
    }
}

impl std::fmt::Display for Road {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The whole car and its brake-ECU calibration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// Body, aerodynamics and road loads (`[body]`).
    pub body: Body,
    /// Wheel inertia and tyre radius (`[wheels]`).
    pub wheels: Wheels,
    /// Reduction gear and rotor inertia (`[driveline]`).
    pub driveline: Driveline,
    /// Friction brakes and ABS (`[brakes]`).
    pub brakes: Brakes,
    /// Traction motor (`[motor]`).
    pub motor: MotorConfig,
    /// Traction battery (`[battery]`).
    pub battery: BatteryConfig,
    /// Brake-ECU calibration of the rule-based strategies (`[calibration]`).
    pub calibration: Calibration,
    /// Pacejka sets and slip limits of the road presets (`[roads.*]`).
    pub roads: Roads,
}

impl Roads {
    /// The set of one preset.
    pub fn get(&self, road: Road) -> &RoadConfig {
        match road {
            Road::Dry => &self.dry,
            Road::Wet => &self.wet,
            Road::Snow => &self.snow,
            Road::Ice => &self.ice,
        }
    }
}

/// Checks that `value` is finite and passes `ok`; otherwise an error naming `key`.
pub(crate) fn check(file: &str, key: &str, value: f64, ok: bool, what: &str) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::invalid(file, key, format!("{value} is not a finite number")));
    }
    if !ok {
        return Err(Error::invalid(file, key, format!("{}: must be {what}", short(value))));
    }
    Ok(())
}

/// `x` as a reader wants it echoed: plain for ordinary magnitudes, scientific notation
/// beyond (1e300 is `1e300`, not three hundred digits).
pub(crate) fn short(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `e` with its file named as `file:line` when it is an invalid value whose key `line` finds
/// in the file (as an editor shows it); any other error unchanged.
pub(crate) fn with_line(e: Error, line: impl FnOnce(&str) -> Option<usize>) -> Error {
    match e {
        Error::Invalid { file, key, message } => match line(&key) {
            Some(n) => Error::Invalid {
                file: format!("{file}:{n}"),
                key,
                message,
            },
            None => Error::Invalid { file, key, message },
        },
        other => other,
    }
}

/// The 1-based line of `key` (dotted, e.g. `body.mass_kg`, `roads.dry.b`,
/// `battery.ocv_cell_v[3]`) in TOML `text`, if the file gives it: the `key = ...` line under
/// its `[section]` header.
fn line_of(text: &str, key: &str) -> Option<usize> {
    let key = key.split('[').next()?;
    let (section, field) = key.rsplit_once('.')?;
    let mut in_section = false;
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if let Some(h) = l.strip_prefix('[') {
            in_section = h.trim_end_matches(']').trim() == section;
        } else if in_section {
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == field {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// `v` within [lo, hi] (finite), the range a car or van can have: `reason` says why.
fn within(file: &str, key: &str, v: f64, lo: f64, hi: f64, reason: &str) -> Result<()> {
    check(file, key, v, v >= lo && v <= hi, &format!("in [{lo}, {hi}] ({reason})"))
}

fn positive(file: &str, key: &str, v: f64) -> Result<()> {
    check(file, key, v, v > 0.0, "> 0")
}

fn non_negative(file: &str, key: &str, v: f64) -> Result<()> {
    check(file, key, v, v >= 0.0, ">= 0")
}

/// Checks a table axis: at least two finite points, strictly increasing.
pub(crate) fn check_axis(file: &str, key: &str, xs: &[f64]) -> Result<()> {
    if xs.len() < 2 {
        return Err(Error::invalid(
            file,
            key,
            format!("needs at least 2 points, has {}", xs.len()),
        ));
    }
    for (i, x) in xs.iter().enumerate() {
        if !x.is_finite() {
            return Err(Error::invalid(
                file,
                &format!("{key}[{i}]"),
                format!("{x} is not a finite number"),
            ));
        }
        if i > 0 && *x <= xs[i - 1] {
            return Err(Error::invalid(
                file,
                &format!("{key}[{i}]"),
                format!("{x} after {}: the table must be strictly increasing", xs[i - 1]),
            ));
        }
    }
    Ok(())
}

impl VehicleConfig {
    /// Loads a (partial) vehicle TOML file over the defaults and validates it.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = crate::input::read_text(path)?;
        let name = path.display().to_string();
        let mut cfg = Self::from_toml_str(&text, &name)?;
        // A loss map path is relative to the vehicle file.
        if !cfg.motor.loss_map_csv.is_empty() {
            let p = Path::new(&cfg.motor.loss_map_csv);
            if p.is_relative() {
                if let Some(dir) = path.parent() {
                    cfg.motor.loss_map_csv = dir.join(p).display().to_string();
                }
            }
            if let Err(e) = std::fs::metadata(&cfg.motor.loss_map_csv) {
                return Err(Error::invalid(
                    &name,
                    "motor.loss_map_csv",
                    format!("cannot read {}: {e}", cfg.motor.loss_map_csv),
                ));
            }
        }
        Ok(cfg)
    }

    /// Parses TOML text (named `file` in messages) over the defaults and validates it.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self> {
        let cfg: Self = toml::from_str(text).map_err(|e| Error::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        // A value the file gives is named with its line (`car.toml:7`), as an editor shows it.
        cfg.validate(file).map_err(|e| with_line(e, |key| line_of(text, key)))?;
        Ok(cfg)
    }

    /// The car's top speed through the gear, m/s: the motor's top speed
    /// (`motor.max_speed_rpm`) / `driveline.gear_ratio` · `wheels.tire_radius_m`.
    pub fn top_speed_mps(&self) -> f64 {
        crate::units::rpm_to_radps(self.motor.max_speed_rpm) / self.driveline.gear_ratio * self.wheels.tire_radius_m
    }

    /// Checks every value for physical sense; `file` names the source in errors.
    pub fn validate(&self, file: &str) -> Result<()> {
        self.validate_body_and_wheels(file)?;
        self.validate_driveline_and_brakes(file)?;
        self.validate_motor(file)?;
        self.validate_battery(file)?;
        self.validate_calibration(file)?;
        self.validate_roads(file)?;
        Ok(())
    }

    /// Checks the body (mass, geometry, aero, rolling resistance, grade) and the wheels.
    fn validate_body_and_wheels(&self, file: &str) -> Result<()> {
        let b = &self.body;
        within(
            file,
            "body.mass_kg",
            b.mass_kg,
            300.0,
            10000.0,
            "a microcar to a heavy van",
        )?;
        within(
            file,
            "body.wheelbase_m",
            b.wheelbase_m,
            1.5,
            5.0,
            "passenger cars and vans",
        )?;
        check(
            file,
            "body.cg_to_front_axle_m",
            b.cg_to_front_axle_m,
            b.cg_to_front_axle_m > 0.0 && b.cg_to_front_axle_m < b.wheelbase_m,
            "between 0 and the wheelbase (exclusive)",
        )?;
        check(
            file,
            "body.cg_height_m",
            b.cg_height_m,
            b.cg_height_m > 0.0 && b.cg_height_m < b.wheelbase_m && b.cg_height_m <= 2.0,
            "> 0, below the wheelbase and at most 2 m",
        )?;
        within(
            file,
            "body.drag_coefficient",
            b.drag_coefficient,
            0.0,
            2.0,
            "a flat plate is about 1.2",
        )?;
        within(
            file,
            "body.frontal_area_m2",
            b.frontal_area_m2,
            0.0,
            10.0,
            "a van is about 4 m²",
        )?;
        within(
            file,
            "body.air_density_kgpm3",
            b.air_density_kgpm3,
            0.0,
            2.0,
            "sea level at −40 °C is 1.5 kg/m³",
        )?;
        check(
            file,
            "body.rolling_resistance",
            b.rolling_resistance,
            (0.0..0.1).contains(&b.rolling_resistance),
            "in [0, 0.1)",
        )?;
        check(
            file,
            "body.grade_pct",
            b.grade_pct,
            b.grade_pct.abs() <= 30.0,
            "within ±30 %",
        )?;

        within(
            file,
            "wheels.wheel_inertia_kgm2",
            self.wheels.wheel_inertia_kgm2,
            0.05,
            20.0,
            "one wheel and tyre; a truck wheel is about 15 kg·m²",
        )?;
        within(
            file,
            "wheels.tire_radius_m",
            self.wheels.tire_radius_m,
            0.15,
            0.6,
            "rolling radius of car and van tyres",
        )?;
        Ok(())
    }

    /// Checks the driveline (ratio, efficiency, rotor inertia) and the friction brakes and ABS.
    fn validate_driveline_and_brakes(&self, file: &str) -> Result<()> {
        let d = &self.driveline;
        within(
            file,
            "driveline.gear_ratio",
            d.gear_ratio,
            1.0,
            25.0,
            "single-speed EV reductions are 7–12",
        )?;
        check(
            file,
            "driveline.efficiency",
            d.efficiency,
            d.efficiency > 0.0 && d.efficiency <= 1.0,
            "in (0, 1]",
        )?;
        within(
            file,
            "driveline.rotor_inertia_kgm2",
            d.rotor_inertia_kgm2,
            0.0,
            2.0,
            "EV rotors are 0.02–0.2 kg·m²",
        )?;

        let br = &self.brakes;
        check(
            file,
            "brakes.front_share",
            br.front_share,
            br.front_share > 0.0 && br.front_share <= 1.0,
            "in (0, 1]",
        )?;
        within(
            file,
            "brakes.time_constant_s",
            br.time_constant_s,
            0.005,
            1.0,
            "hydraulic brakes respond in 0.05–0.3 s",
        )?;
        within(
            file,
            "brakes.rate_limit_nmps",
            br.rate_limit_nmps,
            100.0,
            1000000.0,
            "N·m/s of a hydraulic unit",
        )?;
        within(
            file,
            "brakes.max_front_torque_nm",
            br.max_front_torque_nm,
            100.0,
            30000.0,
            "front axle brake torque of cars and vans",
        )?;
        check(
            file,
            "brakes.abs_min_slip",
            br.abs_min_slip,
            br.abs_min_slip > 0.0 && br.abs_min_slip < 1.0,
            "in (0, 1)",
        )?;
        check(
            file,
            "brakes.abs_release_slip",
            br.abs_release_slip,
            br.abs_release_slip > br.abs_min_slip && br.abs_release_slip < 1.0,
            "above brakes.abs_min_slip and below 1",
        )?;
        within(
            file,
            "brakes.abs_wheel_decel_mps2",
            br.abs_wheel_decel_mps2,
            0.5,
            200.0,
            "m/s² of slip-velocity rate",
        )?;
        within(
            file,
            "brakes.abs_release_rate_nmps",
            br.abs_release_rate_nmps,
            100.0,
            10000000.0,
            "N·m/s",
        )?;
        within(
            file,
            "brakes.abs_reapply_rate_nmps",
            br.abs_reapply_rate_nmps,
            100.0,
            10000000.0,
            "N·m/s",
        )?;
        within(
            file,
            "brakes.abs_min_speed_mps",
            br.abs_min_speed_mps,
            0.0,
            10.0,
            "ABS works down to walking pace",
        )?;
        within(
            file,
            "brakes.abs_period_s",
            br.abs_period_s,
            1e-5,
            0.05,
            "ABS ECU loops run 1-20 ms",
        )?;
        // Rotating parts: their equivalent mass (4·J_w + J_rotor·i_t²)/R_t² at most 30 % of the
        // car's (a car is 3–5 %).
        let r = self.wheels.tire_radius_m;
        let rotating_kg =
            (4.0 * self.wheels.wheel_inertia_kgm2 + d.rotor_inertia_kgm2 * d.gear_ratio * d.gear_ratio) / (r * r);
        check(
            file,
            "wheels.wheel_inertia_kgm2",
            self.wheels.wheel_inertia_kgm2,
            rotating_kg <= 0.3 * self.body.mass_kg,
            &format!(
                "small enough that the rotating parts' equivalent mass ({rotating_kg:.0} kg, with driveline.rotor_inertia_kgm2) stays below 30 % of body.mass_kg"
            ),
        )?;
        Ok(())
    }

    /// Checks the motor: envelope, lag, loss map or its parametric model.
    fn validate_motor(&self, file: &str) -> Result<()> {
        let m = &self.motor;
        within(
            file,
            "motor.peak_torque_nm",
            m.peak_torque_nm,
            1.0,
            5000.0,
            "traction motors of cars and vans",
        )?;
        within(
            file,
            "motor.peak_power_w",
            m.peak_power_w,
            1000.0,
            1000000.0,
            "1 kW to 1 MW",
        )?;
        within(
            file,
            "motor.regen_peak_torque_nm",
            m.regen_peak_torque_nm,
            0.0,
            5000.0,
            "as the drive torque",
        )?;
        within(
            file,
            "motor.regen_peak_power_w",
            m.regen_peak_power_w,
            0.0,
            1000000.0,
            "as the drive power",
        )?;
        within(
            file,
            "motor.max_speed_rpm",
            m.max_speed_rpm,
            1000.0,
            30000.0,
            "EV motors run to 12 000–20 000 rpm",
        )?;
        within(
            file,
            "motor.time_constant_s",
            m.time_constant_s,
            0.0001,
            0.5,
            "motor torque responds in milliseconds",
        )?;
        within(
            file,
            "motor.loss_copper_w_per_nm2",
            m.loss_copper_w_per_nm2,
            0.0,
            10.0,
            "W/(N·m)²; 10 would lose 900 kW at 300 N·m",
        )?;
        within(
            file,
            "motor.loss_iron_w_per_radps",
            m.loss_iron_w_per_radps,
            0.0,
            100.0,
            "W/(rad/s); 100 would lose 125 kW at 12 000 rpm",
        )?;
        within(
            file,
            "motor.loss_windage_w_per_radps3",
            m.loss_windage_w_per_radps3,
            0.0,
            0.0001,
            "W/(rad/s)³; 1e-4 would lose 200 kW at 12 000 rpm",
        )?;
        within(
            file,
            "motor.loss_constant_w",
            m.loss_constant_w,
            0.0,
            20000.0,
            "standby loss of inverter and motor, W",
        )?;
        // The generated table holds torque × speed points: bounded so that it fits in memory.
        const MAX_LOSS_MAP_POINTS: usize = 1000;
        if !(2..=MAX_LOSS_MAP_POINTS).contains(&m.loss_map_torque_points) {
            return Err(Error::invalid(
                file,
                "motor.loss_map_torque_points",
                "must be in 2..=1000",
            ));
        }
        if !(2..=MAX_LOSS_MAP_POINTS).contains(&m.loss_map_speed_points) {
            return Err(Error::invalid(
                file,
                "motor.loss_map_speed_points",
                "must be in 2..=1000",
            ));
        }
        let top_speed_mps = self.top_speed_mps();
        // The motor idling at top speed must not need more than its rated power.
        let w_max = crate::units::rpm_to_radps(m.max_speed_rpm);
        let idle_w = m.loss_constant_w + m.loss_iron_w_per_radps * w_max + m.loss_windage_w_per_radps3 * w_max.powi(3);
        check(
            file,
            "motor.loss_constant_w",
            m.loss_constant_w,
            idle_w <= m.peak_power_w,
            &format!(
                "small enough that the idle loss at top speed ({idle_w:.0} W: constant + iron + windage terms) stays below motor.peak_power_w"
            ),
        )?;
        check(
            file,
            "motor.max_speed_rpm",
            m.max_speed_rpm,
            top_speed_mps > 20.0,
            &format!(
                "high enough for at least 20 m/s at the wheels ({top_speed_mps:.1} m/s with driveline.gear_ratio and wheels.tire_radius_m)"
            ),
        )?;
        // The generated table's far corner (the larger peak torque, the top speed) cannot
        // overflow: the ranges above bound its loss and T·ω to 2.7e8 W at most
        // (`the_loss_models_far_corner_is_finite_across_the_stated_ranges`). A check here for a
        // non-finite corner, from before those ranges, could no longer fail (cargo-mutants,
        // docs/testing.md) and is gone.
        Ok(())
    }

    /// Checks the battery: cells, capacity, resistance, OCV curve, charge-limit table, temperature.
    fn validate_battery(&self, file: &str) -> Result<()> {
        let bt = &self.battery;
        if bt.cells_in_series == 0 || bt.cells_in_series > 1000 {
            return Err(Error::invalid(
                file,
                "battery.cells_in_series",
                format!(
                    "{}: must be in 1..=1000 (an 800 V pack has about 200)",
                    bt.cells_in_series
                ),
            ));
        }
        within(
            file,
            "battery.capacity_ah",
            bt.capacity_ah,
            0.1,
            2000.0,
            "cell capacity of traction packs",
        )?;
        within(
            file,
            "battery.internal_resistance_ohm",
            bt.internal_resistance_ohm,
            0.0,
            5.0,
            "pack resistance; traction packs are 0.05–0.5 Ω",
        )?;
        check_axis(file, "battery.ocv_soc", &bt.ocv_soc)?;
        if bt.ocv_cell_v.len() != bt.ocv_soc.len() {
            return Err(Error::invalid(
                file,
                "battery.ocv_cell_v",
                format!(
                    "has {} values but battery.ocv_soc has {}",
                    bt.ocv_cell_v.len(),
                    bt.ocv_soc.len()
                ),
            ));
        }
        for (i, v) in bt.ocv_cell_v.iter().enumerate() {
            let key = format!("battery.ocv_cell_v[{i}]");
            positive(file, &key, *v)?;
            if i > 0 && *v < bt.ocv_cell_v[i - 1] {
                return Err(Error::invalid(
                    file,
                    &key,
                    format!("{v} after {}: OCV must not decrease with SOC", bt.ocv_cell_v[i - 1]),
                ));
            }
        }
        if bt.ocv_soc[0] > 0.0 || *bt.ocv_soc.last().unwrap() < 1.0 {
            return Err(Error::invalid(file, "battery.ocv_soc", "must span SOC 0 to 1"));
        }
        let vmax = bt.max_cell_voltage_v;
        check(
            file,
            "battery.max_cell_voltage_v",
            vmax,
            vmax >= *bt.ocv_cell_v.last().unwrap(),
            "at least the OCV at full charge",
        )?;
        within(
            file,
            "battery.max_discharge_current_a",
            bt.max_discharge_current_a,
            1.0,
            5000.0,
            "A",
        )?;
        within(
            file,
            "battery.max_charge_current_a",
            bt.max_charge_current_a,
            0.0,
            5000.0,
            "A",
        )?;
        check_axis(file, "battery.charge_limit_soc", &bt.charge_limit_soc)?;
        if bt.charge_limit_temperature_c.len() == 1 {
            check(
                file,
                "battery.charge_limit_temperature_c[0]",
                bt.charge_limit_temperature_c[0],
                true,
                "",
            )?;
        } else {
            check_axis(
                file,
                "battery.charge_limit_temperature_c",
                &bt.charge_limit_temperature_c,
            )?;
        }
        if bt.charge_limit_fraction.len() != bt.charge_limit_temperature_c.len() {
            return Err(Error::invalid(
                file,
                "battery.charge_limit_fraction",
                format!(
                    "has {} rows but battery.charge_limit_temperature_c has {} temperatures",
                    bt.charge_limit_fraction.len(),
                    bt.charge_limit_temperature_c.len()
                ),
            ));
        }
        for (r, row) in bt.charge_limit_fraction.iter().enumerate() {
            if row.len() != bt.charge_limit_soc.len() {
                return Err(Error::invalid(
                    file,
                    &format!("battery.charge_limit_fraction[{r}]"),
                    format!(
                        "has {} values but battery.charge_limit_soc has {}",
                        row.len(),
                        bt.charge_limit_soc.len()
                    ),
                ));
            }
            for (i, f) in row.iter().enumerate() {
                let key = format!("battery.charge_limit_fraction[{r}][{i}]");
                check(file, &key, *f, (0.0..=1.0).contains(f), "in [0, 1]")?;
                if i > 0 && *f > row[i - 1] {
                    return Err(Error::invalid(file, &key, "the charge limit must not rise with SOC"));
                }
            }
        }
        check(
            file,
            "battery.temperature_c",
            bt.temperature_c,
            (-40.0..=80.0).contains(&bt.temperature_c),
            "in [-40, 80] °C",
        )?;
        Ok(())
    }

    /// Checks the strategies' calibration (regen fade, parallel share, series slip thresholds).
    fn validate_calibration(&self, file: &str) -> Result<()> {
        let c = &self.calibration;
        non_negative(file, "calibration.regen_fade_low_mps", c.regen_fade_low_mps)?;
        check(
            file,
            "calibration.regen_fade_high_mps",
            c.regen_fade_high_mps,
            c.regen_fade_high_mps > c.regen_fade_low_mps,
            "above calibration.regen_fade_low_mps",
        )?;
        check(
            file,
            "calibration.parallel_regen_share",
            c.parallel_regen_share,
            (0.0..=1.0).contains(&c.parallel_regen_share),
            "in [0, 1]",
        )?;
        check(
            file,
            "calibration.series_slip_threshold_fraction",
            c.series_slip_threshold_fraction,
            c.series_slip_threshold_fraction > 0.0 && c.series_slip_threshold_fraction < 1.0,
            "in (0, 1)",
        )?;
        within(
            file,
            "calibration.series_recovery_rate_per_s",
            c.series_recovery_rate_per_s,
            0.01,
            1000.0,
            "1/s",
        )?;
        Ok(())
    }

    /// Checks the Pacejka set and slip limit of every road.
    fn validate_roads(&self, file: &str) -> Result<()> {
        for road in Road::ALL {
            let r = self.roads.get(road);
            let k = |f: &str| format!("roads.{}.{}", road.name(), f);
            within(file, &k("b"), r.b, 0.1, 100.0, "Pacejka stiffness factor of car tyres")?;
            check(file, &k("c"), r.c, r.c > 0.0 && r.c < 3.0, "in (0, 3)")?;
            check(file, &k("d"), r.d, r.d > 0.0 && r.d <= 2.0, "in (0, 2]")?;
            check(file, &k("e"), r.e, r.e <= 1.0, "<= 1")?;
            check(
                file,
                &k("slip_limit"),
                r.slip_limit,
                r.slip_limit > 0.0 && r.slip_limit < 1.0,
                "in (0, 1)",
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn template_parses_to_the_defaults() {
        let cfg = VehicleConfig::from_toml_str(DEFAULT_VEHICLE_TOML, "default").unwrap();
        assert_eq!(cfg, VehicleConfig::default());
    }

    #[test]
    fn every_template_key_has_a_comment() {
        let lines: Vec<&str> = DEFAULT_VEHICLE_TOML.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim();
            if t.is_empty() || t.starts_with('#') || t.starts_with('[') {
                continue;
            }
            assert!(
                lines[i - 1].trim().starts_with('#'),
                "line {}: `{t}` has no comment",
                i + 1
            );
        }
    }

    #[test]
    fn partial_file_overrides_only_its_keys() {
        let cfg = VehicleConfig::from_toml_str("[body]\nmass_kg = 1500.0\n", "x.toml").unwrap();
        assert_eq!(cfg.body.mass_kg, 1500.0);
        assert_eq!(cfg.body.wheelbase_m, 2.675);
        assert_eq!(cfg.motor, MotorConfig::default());
    }

    fn err(text: &str) -> String {
        VehicleConfig::from_toml_str(text, "car.toml").unwrap_err().to_string()
    }

    #[test]
    fn impossible_values_name_key_and_file() {
        let e = err("[body]\nmass_kg = -5.0\n");
        assert!(e.contains("car.toml") && e.contains("body.mass_kg"), "{e}");
        let e = err("[body]\ncg_height_m = 3.0\n");
        assert!(e.contains("body.cg_height_m"), "{e}");
        let e = err("[brakes]\nfront_share = 0.0\n");
        assert!(e.contains("brakes.front_share"), "{e}");
        let e = err("[brakes]\nfront_share = 1.5\n");
        assert!(e.contains("brakes.front_share"), "{e}");
        let e = err("[body]\nmass_kg = nan\n");
        assert!(e.contains("body.mass_kg") && e.contains("finite"), "{e}");
        let e = err("[battery]\nocv_soc = [0.0, 0.5, 0.4, 1.0]\nocv_cell_v = [3.0, 3.5, 3.6, 4.2]\n");
        assert!(e.contains("battery.ocv_soc[2]") && e.contains("increasing"), "{e}");
        let e = err("[battery]\ncharge_limit_temperature_c = [10.0, 25.0]\n\
             charge_limit_fraction = [[1, 1, 1, 1, 1, 0], [1, 1, 0.8, 0.9, 0.36, 0]]\n");
        assert!(e.contains("battery.charge_limit_fraction[1][3]"), "{e}");
    }

    #[test]
    fn an_invalid_value_is_named_with_its_line() {
        let text = "# my car\n[body]\nwheelbase_m = 2.7\nmass_kg = -5.0\n\n[roads.wet]\nb = 1e6\n";
        let e = VehicleConfig::from_toml_str(text, "car.toml").unwrap_err().to_string();
        assert!(e.starts_with("car.toml:4: invalid value for `body.mass_kg`"), "{e}");
        let text = "[roads.dry]\nc = 1.9\n[roads.wet]\nb = 1e6\n";
        let e = VehicleConfig::from_toml_str(text, "car.toml").unwrap_err().to_string();
        assert!(e.starts_with("car.toml:4: invalid value for `roads.wet.b`"), "{e}");
        // A cross-field check on a key the file does not give (a gear so long that the motor's
        // top speed is under 20 m/s at the wheels) keeps the file's name alone.
        let e = VehicleConfig::from_toml_str("[driveline]\ngear_ratio = 25.0\n", "car.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("car.toml: invalid value for `motor.max_speed_rpm`"),
            "{e}"
        );
    }

    #[test]
    fn a_partial_road_table_keeps_that_roads_other_defaults() {
        let cfg = VehicleConfig::from_toml_str("[roads.wet]\nslip_limit = 0.1\n", "x.toml").unwrap();
        let d = Roads::default();
        assert_eq!(
            cfg.roads.wet,
            RoadConfig {
                slip_limit: 0.1,
                ..d.wet
            }
        );
        assert_eq!(cfg.roads.dry, d.dry);
        let e = VehicleConfig::from_toml_str("[roads.wet]\nmu = 0.1\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("mu"), "{e}");
    }

    /// One scalar numeric key of the template with the range its comment documents.
    struct Documented {
        /// Dotted key, e.g. `roads.dry.b`.
        key: String,
        /// An integer key (written without a decimal point).
        integer: bool,
        /// (value, closed) of each end; an infinite value is no bound.
        lo: (f64, bool),
        hi: (f64, bool),
    }

    /// Every scalar numeric key of [`DEFAULT_VEHICLE_TOML`] with the `Range: [lo, hi]` of its
    /// comment (`(` or `)` for an open end, `inf` for none). Panics on a numeric key whose
    /// comment documents no range, so that a new key cannot go undocumented.
    fn documented_ranges() -> Vec<Documented> {
        let lines: Vec<&str> = DEFAULT_VEHICLE_TOML.lines().collect();
        let mut section = "";
        let mut out = Vec::new();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim();
            if t.starts_with('[') {
                section = t.trim_matches(|c| c == '[' || c == ']');
                continue;
            }
            if t.starts_with('#') {
                continue;
            }
            let Some((name, value)) = t.split_once('=') else {
                continue;
            };
            let value = value.trim();
            if value.parse::<f64>().is_err() {
                continue; // arrays, strings, booleans
            }
            let key = format!("{section}.{}", name.trim());
            let comment = lines[i - 1];
            let range = comment
                .split_once("Range: ")
                .unwrap_or_else(|| panic!("line {}: `{key}` documents no range", i + 1))
                .1;
            let open = range.chars().next().unwrap();
            let close_at = range.find([']', ')']).unwrap();
            let (a, b) = range[1..close_at].split_once(", ").unwrap();
            let num = |x: &str| x.parse::<f64>().unwrap_or_else(|_| panic!("`{key}`: bad bound {x}"));
            let (lo, hi) = (num(a), num(b));
            out.push(Documented {
                key,
                integer: !value.contains(['.', 'e']),
                lo: (lo, open == '['),
                hi: (hi, range.as_bytes()[close_at] == b']'),
            });
        }
        out
    }

    /// A file holding `key = v` alone, validated: Ok, or the key the refusal names and the
    /// whole message. The key sits on line 2, under its section's header.
    fn with_value(key: &str, v: &str) -> std::result::Result<(), (String, String)> {
        let (section, field) = key.rsplit_once('.').unwrap();
        let text = format!("[{section}]\n{field} = {v}\n");
        match VehicleConfig::from_toml_str(&text, "car.toml") {
            Ok(_) => Ok(()),
            Err(e @ Error::Invalid { .. }) => {
                let Error::Invalid { ref key, .. } = e else {
                    unreachable!()
                };
                Err((key.clone(), e.to_string()))
            }
            Err(e) => panic!("`{key} = {v}`: not a validation error: {e}"),
        }
    }

    /// Every scalar numeric key of the template documents its range, and the validation is
    /// that range: each closed end is accepted and each open end refused, and a value just
    /// beyond either end (relative 1e-9, or 1 for integers) is refused naming the key and its
    /// line; NaN and ±∞ are refused as not finite. A check the code lacks, a bound that
    /// differs from the documented one, or `<` where the comment says `]` fails it.
    ///
    /// Where another key's check refuses a documented end at the defaults (the car's other
    /// values bound it), that refusal is listed below with the key and words it must name.
    #[test]
    fn every_documented_range_is_the_validated_one() {
        // (key, end) → (key refused, words of its message): a documented end (or, for an open
        // one, the value just inside it) that the defaults' cross-field checks refuse.
        const LO: bool = false;
        const HI: bool = true;
        let cross = [
            // 4·20 kg·m² of wheels: 871 kg of equivalent rotating mass, above 30 % of 1928 kg.
            ("wheels.wheel_inertia_kgm2", HI, "wheels.wheel_inertia_kgm2", "(871 kg"),
            // The rotor's J·i_t² = 137 kg·m² at 2 kg·m²: 1493 kg equivalent.
            (
                "driveline.rotor_inertia_kgm2",
                HI,
                "wheels.wheel_inertia_kgm2",
                "(1493 kg",
            ),
            // i_t = 25: 12 000 rpm gives 15.5 m/s at the wheels.
            (
                "driveline.gear_ratio",
                HI,
                "motor.max_speed_rpm",
                "20 m/s at the wheels (15.5 m/s",
            ),
            // 1000 rpm: 3.9 m/s at the wheels.
            (
                "motor.max_speed_rpm",
                LO,
                "motor.max_speed_rpm",
                "20 m/s at the wheels (3.9 m/s",
            ),
            // 1 kW of rated power against 3.7 kW of idle loss at top speed.
            (
                "motor.peak_power_w",
                LO,
                "motor.loss_constant_w",
                "idle loss at top speed (3655 W",
            ),
            // k_w = 1e-4: 198 kW of windage at 12 000 rpm, 201 kW in all, against 150 kW rated.
            (
                "motor.loss_windage_w_per_radps3",
                HI,
                "motor.loss_constant_w",
                "idle loss at top speed (201103 W",
            ),
            // Just below 1, above the default release slip 0.3.
            (
                "brakes.abs_min_slip",
                HI,
                "brakes.abs_release_slip",
                "above brakes.abs_min_slip",
            ),
        ];
        let ranges = documented_ranges();
        assert!(ranges.len() >= 60, "{} keys", ranges.len());
        let mut crossed = Vec::new();
        let fmt = |r: &Documented, x: f64| {
            if r.integer {
                format!("{}", x as i64)
            } else {
                format!("{x:e}")
            }
        };
        for r in &ranges {
            let refused_here = |v: &str| match with_value(&r.key, v) {
                Err((k, m)) => {
                    assert_eq!(k, r.key, "`{} = {v}` refused naming another key: {m}", r.key);
                    assert!(
                        m.starts_with(&format!("car.toml:2: invalid value for `{}`", r.key)),
                        "{m}"
                    );
                    m
                }
                Ok(()) => panic!("`{} = {v}` accepted, outside its documented range", r.key),
            };
            let accepted_here = |x: f64, end: bool, crossed: &mut Vec<(String, bool)>| {
                let v = fmt(r, x);
                if let Err((k, m)) = with_value(&r.key, &v) {
                    let Some(c) = cross.iter().find(|c| c.0 == r.key && c.1 == end) else {
                        panic!("`{} = {v}` refused, inside its documented range: {m}", r.key)
                    };
                    assert!(k == c.2 && m.contains(c.3), "`{} = {v}`: {m}", r.key);
                    crossed.push((r.key.clone(), end));
                }
            };
            let step = |x: f64| if r.integer { 1.0 } else { 1e-9 * x.abs().max(1.0) };
            for (end, (x, closed), sign) in [(LO, r.lo, -1.0), (HI, r.hi, 1.0)] {
                if x.is_infinite() {
                    continue;
                }
                let out = x + sign * step(x);
                let inside = x - sign * step(x);
                assert!(out != x && inside != x, "`{}`: step below the resolution at {x}", r.key);
                refused_here(&fmt(r, out));
                if closed {
                    accepted_here(x, end, &mut crossed);
                } else {
                    refused_here(&fmt(r, x));
                    accepted_here(inside, end, &mut crossed);
                }
            }
            if !r.integer {
                for v in ["nan", "inf", "-inf"] {
                    let m = refused_here(v);
                    assert!(m.contains("finite"), "{m}");
                }
            }
        }
        // Every listed cross-field refusal happened (the list holds no stale entry).
        for c in cross {
            assert!(
                crossed.iter().any(|(k, end)| *k == c.0 && *end == c.1),
                "`{}`'s {} end was accepted: drop it from the list",
                c.0,
                if c.1 { "upper" } else { "lower" }
            );
        }
    }

    /// The battery's tables at the edges of their checks: what is accepted exactly at each
    /// edge (two points, a span of exactly 0 to 1, a flat OCV step, fractions of exactly 0 and
    /// 1 and a flat step, one temperature row) and each refusal with its key and words.
    #[test]
    fn the_battery_tables_are_checked_at_their_edges() {
        let ok = |text: &str| {
            if let Err(e) = VehicleConfig::from_toml_str(text, "car.toml") {
                panic!("refused:\n{text}\n{e}");
            }
        };
        ok("[battery]\nocv_soc = [0.0, 1.0]\nocv_cell_v = [3.0, 4.2]\n");
        ok("[battery]\nocv_soc = [0.0, 0.5, 1.0]\nocv_cell_v = [3.6, 3.6, 4.2]\n");
        ok(
            "[battery]\ncharge_limit_soc = [0.0, 0.5, 1.0]\ncharge_limit_temperature_c = [25.0]\n\
            charge_limit_fraction = [[1.0, 1.0, 0.0]]\n",
        );
        let refused = |text: &str, key: &str, words: &str| {
            let e = err(text);
            assert!(
                e.contains(&format!("invalid value for `{key}`")) && e.contains(words),
                "{text}\nwanted `{key}` and \"{words}\": {e}"
            );
        };
        let b = "[battery]\n";
        refused(
            &format!("{b}ocv_soc = [0.0]\nocv_cell_v = [4.2]\n"),
            "battery.ocv_soc",
            "at least 2 points, has 1",
        );
        refused(
            &format!("{b}ocv_soc = [0.0, 0.5, 0.5, 1.0]\nocv_cell_v = [3.0, 3.5, 3.6, 4.2]\n"),
            "battery.ocv_soc[2]",
            "strictly increasing",
        );
        refused(
            &format!("{b}ocv_soc = [0.0, nan, 1.0]\nocv_cell_v = [3.0, 3.5, 4.2]\n"),
            "battery.ocv_soc[1]",
            "not a finite number",
        );
        refused(
            &format!("{b}ocv_cell_v = [3.0, 3.5, 4.2]\n"),
            "battery.ocv_cell_v",
            "has 3 values but battery.ocv_soc has 9",
        );
        refused(
            &format!("{b}ocv_soc = [0.0, 1.0]\nocv_cell_v = [0.0, 4.2]\n"),
            "battery.ocv_cell_v[0]",
            "> 0",
        );
        refused(
            &format!("{b}ocv_soc = [0.0, 0.5, 1.0]\nocv_cell_v = [3.6, 3.5, 4.2]\n"),
            "battery.ocv_cell_v[1]",
            "must not decrease",
        );
        refused(
            &format!("{b}ocv_soc = [0.01, 1.0]\nocv_cell_v = [3.0, 4.2]\n"),
            "battery.ocv_soc",
            "span SOC 0 to 1",
        );
        refused(
            &format!("{b}ocv_soc = [0.0, 0.99]\nocv_cell_v = [3.0, 4.2]\n"),
            "battery.ocv_soc",
            "span SOC 0 to 1",
        );
        refused(
            &format!("{b}charge_limit_soc = [0.5]\n"),
            "battery.charge_limit_soc",
            "at least 2 points",
        );
        refused(
            &format!("{b}charge_limit_temperature_c = [25.0, 10.0]\ncharge_limit_fraction = [[1.0, 1.0, 0.8, 0.68, 0.36, 0.0], [1.0, 1.0, 0.8, 0.68, 0.36, 0.0]]\n"),
            "battery.charge_limit_temperature_c[1]",
            "strictly increasing",
        );
        refused(
            &format!(
                "{b}charge_limit_temperature_c = [nan]\ncharge_limit_fraction = [[1.0, 1.0, 0.8, 0.68, 0.36, 0.0]]\n"
            ),
            "battery.charge_limit_temperature_c[0]",
            "not a finite number",
        );
        refused(
            &format!("{b}charge_limit_temperature_c = [25.0]\n"),
            "battery.charge_limit_fraction",
            "has 4 rows but battery.charge_limit_temperature_c has 1 temperatures",
        );
        refused(
            &format!("{b}charge_limit_temperature_c = [10.0, 25.0]\ncharge_limit_fraction = [[1.0, 1.0, 0.8, 0.68, 0.36, 0.0], [1.0, 0.5]]\n"),
            "battery.charge_limit_fraction[1]",
            "has 2 values but battery.charge_limit_soc has 6",
        );
        for (row, at) in [("[1.000000001, 1.0, 0.0]", 0), ("[1.0, -1e-9, -1e-9]", 1)] {
            refused(
                &format!("{b}charge_limit_soc = [0.0, 0.5, 1.0]\ncharge_limit_temperature_c = [25.0]\ncharge_limit_fraction = [{row}]\n"),
                &format!("battery.charge_limit_fraction[0][{at}]"),
                "in [0, 1]",
            );
        }
        refused(
            &format!("{b}charge_limit_soc = [0.0, 0.5, 1.0]\ncharge_limit_temperature_c = [25.0]\ncharge_limit_fraction = [[0.5, 0.6, 0.0]]\n"),
            "battery.charge_limit_fraction[0][1]",
            "must not rise",
        );
    }

    /// The idle-loss check (the loss at top speed, windage off, against the rated power) at
    /// its edges. The constant loss alone: C₀ = P_peak = 1000 W is exactly allowed and 1001 W
    /// refused. The iron loss alone: 100 W/(rad/s) at 12 000 rpm idles at 100 × 1256.6 =
    /// 125 664 W, refused against 125 kW of rated power and allowed against 126 kW. Each
    /// refusal names the constant loss and prints the idle loss.
    #[test]
    fn the_idle_loss_check_at_its_edges() {
        let text = |peak: f64, iron: f64, c0: f64| {
            format!(
                "[motor]\npeak_power_w = {peak:?}\nloss_iron_w_per_radps = {iron:?}\n\
                 loss_windage_w_per_radps3 = 0.0\nloss_constant_w = {c0:?}\n"
            )
        };
        for (allowed, refused, idle) in [
            (text(1000.0, 0.0, 1000.0), text(1000.0, 0.0, 1001.0), "1001 W"),
            (text(126000.0, 100.0, 0.0), text(125000.0, 100.0, 0.0), "125664 W"),
        ] {
            VehicleConfig::from_toml_str(&allowed, "car.toml").unwrap();
            let e = err(&refused);
            assert!(
                e.contains("`motor.loss_constant_w`") && e.contains(&format!("idle loss at top speed ({idle}")),
                "{e}"
            );
        }
    }

    /// The centre of gravity below the wheelbase, at its edge: on a 1.8 m wheelbase (where
    /// the 2 m bound does not decide) a height of exactly 1.8 m is refused and 1.79 m is not.
    #[test]
    fn the_cg_height_must_be_below_a_short_wheelbase() {
        let text = |h: f64| format!("[body]\nwheelbase_m = 1.8\ncg_height_m = {h:?}\n");
        VehicleConfig::from_toml_str(&text(1.79), "car.toml").unwrap();
        let e = err(&text(1.8));
        assert!(
            e.starts_with("car.toml:3: invalid value for `body.cg_height_m`") && e.contains("below the wheelbase"),
            "{e}"
        );
    }

    /// The ranges alone keep the generated loss table finite: every loss coefficient, both
    /// peak torques and the top speed at the upper ends the template states (which the
    /// cross-checks would refuse together) give a finite loss and T·ω at the table's far
    /// corner, below 1e9 W. Widening a stated range past that fails it.
    #[test]
    fn the_loss_models_far_corner_is_finite_across_the_stated_ranges() {
        let ranges = documented_ranges();
        let hi = |key: &str| {
            let r = ranges.iter().find(|r| r.key == key).unwrap_or_else(|| panic!("{key}"));
            r.hi.0
        };
        let m = MotorConfig {
            peak_torque_nm: hi("motor.peak_torque_nm"),
            regen_peak_torque_nm: hi("motor.regen_peak_torque_nm"),
            max_speed_rpm: hi("motor.max_speed_rpm"),
            loss_copper_w_per_nm2: hi("motor.loss_copper_w_per_nm2"),
            loss_iron_w_per_radps: hi("motor.loss_iron_w_per_radps"),
            loss_windage_w_per_radps3: hi("motor.loss_windage_w_per_radps3"),
            loss_constant_w: hi("motor.loss_constant_w"),
            ..MotorConfig::default()
        };
        let t = m.peak_torque_nm.max(m.regen_peak_torque_nm);
        let w = crate::units::rpm_to_radps(m.max_speed_rpm);
        let corner = crate::plant::motor::parametric_loss(&m, t, w) + t * w;
        assert!(corner.is_finite() && corner < 1e9, "{corner}");
        // The 2.7e8 W that `validate_motor` cites, by hand at today's ends (5000 N·m,
        // 30 000 rpm = 3141.6 rad/s): 10·5000² + 100·3141.6 + 1e-4·3141.6³ + 20 000 +
        // 5000·3141.6 = 2.691e8 W.
        assert!((corner - 2.691e8).abs() < 1e5, "{corner}");
    }

    /// A road prints as its command-line name.
    #[test]
    fn a_road_displays_as_its_name() {
        let shown: Vec<String> = Road::ALL.iter().map(|r| r.to_string()).collect();
        assert_eq!(shown, ["dry", "wet", "snow", "ice"]);
    }

    #[test]
    fn unknown_key_and_bad_type_are_parse_errors() {
        let e = err("[body]\nmass = 1500.0\n");
        assert!(e.contains("car.toml") && e.contains("mass"), "{e}");
        let e = err("[body]\nmass_kg = \"heavy\"\n");
        assert!(e.contains("car.toml") && e.contains("mass_kg"), "{e}");
        let e = err("[body\n");
        assert!(e.contains("car.toml"), "{e}");
    }
}
