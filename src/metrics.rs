//! Run metrics (SPEC §6, paper eq. 29–31): energies, recovery rates, tracking, slip, and the
//! energy audit: every term integrated from its own force and speed (`plant` module docs), so
//! its residual is the integrator's discretisation error and can fail.
//!
//! Integrals are accumulated at every plant step from the step-mean powers of
//! [`StepOutputs`] (never from the decimated record), so they do not depend on the
//! recording rate.

use crate::braking_quality::BrakingQuality;
use crate::fault::Fault;
use crate::plant::tire::SLIP_SPEED_FLOOR_MPS;
use crate::plant::{Plant, PlantState, StepOutputs};
use crate::provenance::{Provenance, SCHEMA_VERSION};
use crate::strategy::{ControllerStats, SolveTimes};
use crate::units::{j_to_kj, mps_to_kmh};
use serde::Serialize;

/// Energies over a run, kJ (SPEC §6). Signs: every entry is a magnitude ≥ 0 except
/// `motor_wheel_net`, `kinetic_change` and `rotational_change`.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct EnergyKj {
    /// E_reg: charging energy at the battery terminals while braking (eq. 30).
    pub regen_battery: f64,
    /// E_brk = E_μf + E_μr + E_μm: braking energy at the wheels (eq. 31).
    pub braking_total: f64,
    /// E_μf = ∫T_f1·ω₁ dt.
    pub friction_front: f64,
    /// E_μr = ∫T_f2·ω₂ dt.
    pub friction_rear: f64,
    /// E_μm = ∫|T_m,wheel|·ω₁ dt while generating.
    pub motor_braking: f64,
    /// The paper's ∫F·u_a dt form: braking tyre force times vehicle speed while braking.
    pub braking_force_work: f64,
    /// Kinetic-energy drop: Σ of every decrease of ½mv² (deceleration phases); translational
    /// only: the wheels' and rotor's rotational energy is in `rotational_change`.
    pub kinetic_drop: f64,
    /// Aerodynamic drag work ∫½ρC_dA_F·v³ dt.
    pub aero: f64,
    /// Rolling-resistance work ∫f_r·m·g·cosθ·v dt.
    pub rolling: f64,
    /// Grade work ∫m·g·sinθ·v dt (negative downhill).
    pub grade: f64,
    /// Tyre slip loss E_slip = ∫−F_x·(v − R·ω) dt with the magic-formula force.
    pub slip: f64,
    /// Energy the integrator's v ≥ 0 constraint removed when the car stopped within a step
    /// (signed: negative means it added energy).
    pub standstill_clamp: f64,
    /// Energy the ω ≥ 0 wheel-lock constraints removed beyond the applied friction (signed).
    pub wheel_hold: f64,
    /// Energy out of the battery at its terminals (traction and losses).
    pub traction_battery: f64,
    /// Net energy out of the battery at its terminals ∫P_e dt over the run, signed (> 0: the
    /// run discharged the battery; traction out minus every charge in).
    pub battery_net: f64,
    /// Net motor work at the wheels ∫T_m,wheel·ω₁ dt (negative while regenerating).
    pub motor_wheel_net: f64,
    /// ΔE_kin, end − start.
    pub kinetic_change: f64,
    /// ΔE_rot, end − start.
    pub rotational_change: f64,
    /// The cycle's own kinematic braking demand for the car (SPEC §6; 0 for stops):
    /// ∫ max(0, −(m_eff·a + F_aero + F_roll + F_grade))·v dt over the target trace.
    pub cycle_braking_demand: f64,
}

/// The four recovery rates in use (SPEC §6), fractions.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct RecoveryRates {
    /// (a) η_reg = E_reg / E_brk, battery energy in ÷ braking energy at the wheels (the paper's).
    pub battery_over_wheel_braking: f64,
    /// (b) E_reg ÷ kinetic-energy drop.
    pub battery_over_kinetic_drop: f64,
    /// (c) E_μm ÷ E_brk, the motor's share of wheel braking energy.
    pub motor_share_of_wheel_braking: f64,
    /// (d) E_reg ÷ battery energy out ("regen adds X % range").
    pub battery_in_over_out: f64,
    /// η_reg against the cycle's own demand: E_reg ÷ `cycle_braking_demand` (0 for stops).
    pub battery_over_cycle_braking_demand: f64,
}

/// Summary of one run: the keys of `summary.json`. Units are in the names (`_kj`, `_s`,
/// `_nm`, ...); rates, shares, slips and SOC are fractions.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Layout version of this summary ([`crate::provenance::SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Strategy name.
    pub strategy: String,
    /// Named scenario, if the run came from one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// Drive cycle name, or the stop's description.
    pub cycle: String,
    /// Road (`dry`, or `dry->ice` after a μ-jump).
    pub road: String,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Distance driven, km.
    pub distance_km: f64,
    /// Net battery energy per distance, `energy_kj.battery_net` / distance, Wh/km (0 for no
    /// distance; negative when the run charged the battery).
    pub consumption_wh_per_km: f64,
    /// Energies, kJ.
    pub energy_kj: EnergyKj,
    /// η_reg (eq. 29) as a fraction.
    pub recovery_rate: f64,
    /// Every recovery rate, fractions.
    pub recovery_rates: RecoveryRates,
    /// State of charge at the start, fraction.
    pub soc_start: f64,
    /// State of charge at the end, fraction.
    pub soc_end: f64,
    /// RMSE of target − actual speed over the control periods, km/h (0 for stops: no target).
    pub speed_rmse_kmh: f64,
    /// Largest |target − actual speed| over the control periods, km/h.
    pub speed_max_error_kmh: f64,
    /// Largest regenerative motor torque magnitude (motor shaft), N·m.
    pub motor_brake_torque_max_nm: f64,
    /// Σ|ΔT_m| of the motor braking command over control periods, N·m.
    pub torque_variation_nm: f64,
    /// Most negative front slip while the car moves (v > v_ε).
    pub slip_front_min: f64,
    /// Most negative rear slip while the car moves (v > v_ε).
    pub slip_rear_min: f64,
    /// Time with front slip beyond −s_max while moving, s.
    pub slip_violation_s: f64,
    /// Time any wheel turns below 5 % of its free-rolling speed while moving, s.
    pub wheel_lock_s: f64,
    /// Residual of the SPEC §6 energy audit, kJ: ∫T_m,wheel·ω₁ dt − (ΔE_kin + ΔE_rot + E_aero +
    /// E_roll + E_grade + E_fric + E_slip + the integrator's constraint terms). Every term is
    /// integrated independently, so this is the discretisation error (shrinks with the step).
    pub energy_balance_residual_kj: f64,
    /// |residual| ÷ the audit's largest term.
    pub energy_balance_rel_error: f64,
    /// Road slip limit s_max used.
    pub slip_limit: f64,
    /// Adhesion use against ECE R13-H and the ideal distribution (SPEC §8).
    pub adhesion: AdhesionUse,
    /// How well the demand was delivered: torque tracking, jerk, time in each limit
    /// ([`crate::braking_quality`]).
    pub braking_quality: BrakingQuality,
    /// Stop scenarios only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop: Option<StopMetrics>,
    /// Injected faults and what they did (empty without faults).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultReport>,
    /// Controller statistics (optimisation-based strategies), deterministic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerStats>,
    /// SAE J2951 drive quality and the speed tolerance band (cycle runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drive_quality: Option<crate::drive_quality::DriveQuality>,
    /// Anything a reader of the figures must know (e.g. a controller that fell back); empty
    /// for a clean run.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// What the run was made from: version, car and model hashes, settings, inputs.
    pub provenance: Provenance,
    /// Wall-clock figures: the only section that varies between identical runs.
    pub timing: Timing,
}

/// Everything a [`Summary`] holds besides what [`Metrics`] accumulates, gathered by the
/// closed loop at the end of a run.
#[derive(Debug, Clone)]
pub struct RunContext {
    /// Strategy name.
    pub strategy: String,
    /// Named scenario, if any.
    pub scenario: Option<String>,
    /// Drive cycle name, or the stop's description.
    pub cycle: String,
    /// Road name.
    pub road: String,
    /// Hard-stop figures (stops only).
    pub stop: Option<StopMetrics>,
    /// What each injected fault did.
    pub faults: Vec<FaultReport>,
    /// Braking-torque tracking, jerk and time in each limit.
    pub braking_quality: BrakingQuality,
    /// Controller statistics, if the strategy has any.
    pub controller: Option<ControllerStats>,
    /// SAE J2951 drive quality (cycle runs).
    pub drive_quality: Option<crate::drive_quality::DriveQuality>,
    /// The demand's own kinematic braking energy for the car, kJ (cycle runs; 0 otherwise).
    pub cycle_braking_demand_kj: f64,
    /// What the run was made from.
    pub provenance: Provenance,
    /// Wall-clock figures.
    pub timing: Timing,
}

/// The warnings of a run with controller statistics `c`: a controller that fell back (its
/// commands in those periods were a shifted plan or friction only, not a solution).
fn warnings(c: Option<&ControllerStats>) -> Vec<String> {
    let mut w = Vec::new();
    if let Some(c) = c.filter(|c| c.fallbacks > 0) {
        let s = &c.status_counts;
        w.push(format!(
            "the controller fell back in {} braking periods ({} of them to friction only): {} solves hit the iteration budget, {} the time budget ({} starved of compute time), {} had a failed line search, {} a non-finite result",
            c.fallbacks,
            c.fallbacks_friction_only,
            s.max_iterations,
            s.out_of_time.saturating_sub(c.starved_periods),
            c.starved_periods,
            s.line_search_failed,
            s.not_finite
        ));
    }
    w
}

/// Running energies since the start of a run, kJ (time-series columns).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunningEnergies {
    /// E_reg so far, kJ.
    pub regen_battery_kj: f64,
    /// Friction braking energy E_μf + E_μr so far, kJ.
    pub friction_kj: f64,
    /// Net battery energy ∫P_e dt so far, kJ (> 0 discharged).
    pub battery_net_kj: f64,
}

/// Wall-clock figures of a run (`summary.json` `timing`): everything that is not
/// deterministic, kept apart so that two runs can be compared field by field without it.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Timing {
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// The controller's solve times, µs (optimisation-based strategies).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solve_time_us: Option<SolveTimes>,
    /// Plant steps taken (deterministic: the work the run took); with the adaptive step
    /// (`plant_step_tolerance_mps`) its trials included.
    pub plant_steps: usize,
    /// Trial steps the adaptive step rejected (0 with the fixed step).
    pub plant_steps_rejected: usize,
}

/// What one injected fault did (`summary.json` `faults` section).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultReport {
    /// The fault as scheduled.
    #[serde(flatten)]
    pub fault: Fault,
    /// When the brake ECU detected a fault at or after the onset, s (`None`: not detected).
    pub detected_at_s: Option<f64>,
    /// What it detected.
    pub detection: Option<String>,
    /// Largest braking shortfall after the onset: demand − (friction + motor braking torque at
    /// the wheels), N·m.
    pub max_shortfall_nm: f64,
    /// Time after the onset with the delivered braking torque below 95 % of the demand, s.
    pub shortfall_s: f64,
    /// Time from the onset to the last moment (within 5 s) the delivered torque was below 95 %
    /// of the demand, s: how long until braking was back within 5 % for good.
    pub recovered_after_s: f64,
}

impl FaultReport {
    /// The report of `fault` before the run: nothing detected, no shortfall.
    pub fn new(fault: Fault) -> Self {
        Self {
            fault,
            detected_at_s: None,
            detection: None,
            max_shortfall_nm: 0.0,
            shortfall_s: 0.0,
            recovered_after_s: 0.0,
        }
    }
}

/// Adhesion use f_i = |F_xi|/F_zi while braking at rates z = −v̇/g in [0.15, 0.8], the range
/// where ECE R13-H asks that the front axle's adhesion use stay above the rear's. On the ideal
/// distribution (I-curve) both equal z.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct AdhesionUse {
    /// Time braking at z in [0.15, 0.8] while moving (> 1 m/s), s.
    pub time_in_range_s: f64,
    /// Share of that time with f₁ ≥ f₂ (ECE R13-H satisfied); 1 if no time in range.
    pub front_above_rear_share: f64,
    /// Time-mean front adhesion use f₁ over that time (0 if none).
    pub front_mean: f64,
    /// Time-mean rear adhesion use f₂ over that time (0 if none).
    pub rear_mean: f64,
    /// Time-mean braking rate z over that time (0 if none).
    pub braking_rate_mean: f64,
}

/// Hard-stop figures (SPEC §6).
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct StopMetrics {
    /// Start speed v₀, km/h.
    pub from_kmh: f64,
    /// Braking intensity z (demand z·m·g·R_t).
    pub intensity: f64,
    /// How the demand was generated: `open_loop` (SPEC §7: ramp to z·m·g·R_t and hold) or
    /// `hold_deceleration_test_driver` (closed loop on the deceleration; not the SPEC's stop).
    pub demand: String,
    /// Brake onset, the instant the demand starts to rise, s since the start of the run.
    pub brake_onset_s: f64,
    /// Distance from brake onset to standstill, m.
    pub stopping_distance_m: f64,
    /// Time from brake onset to standstill, s.
    pub time_to_stop_s: f64,
    /// Mean fully developed deceleration (ECE R13-H, SPEC §6):
    /// (v_b² − v_e²)/(2·(s_e − s_b)) with v_b = 0.8·v₀, v_e = 0.1·v₀ and the positions s_b, s_e
    /// where the speed crosses them, interpolated within the plant step (linear in v², exact
    /// for the step's constant deceleration), m/s².
    pub mfdd_mps2: f64,
    /// Whether the car reached standstill before the time limit.
    pub stopped: bool,
    /// Time from the front slip first passing −s_max to the motor torque falling below 5 % of
    /// its value then (or 1 N·m), s: 0 if regen was already out; `None` if the slip never
    /// passed the limit.
    pub regen_withdrawal_s: Option<f64>,
    /// Time ABS modulated any axle, s.
    pub abs_active_s: f64,
    /// The adhesion-limited ideal stopping distance from v₀ on the road the stop starts on,
    /// m ([`crate::plant::Plant::adhesion_limited_stop_distance`]: every axle at the peak μ,
    /// drag and rolling resistance); `None` if the grade is steeper than the adhesion holds.
    pub adhesion_limited_distance_m: Option<f64>,
}

/// Accumulates the metrics step by step.
#[derive(Debug, Clone)]
pub struct Metrics {
    e: EnergyJ,
    soc_start: f64,
    kin_start: f64,
    rot_start: f64,
    sq_err_sum: f64,
    err_count: usize,
    max_err: f64,
    motor_brake_max: f64,
    torque_variation: f64,
    last_motor_cmd: f64,
    slip_min: [f64; 2],
    slip_violation_s: f64,
    wheel_lock_s: f64,
    slip_limit: f64,
    adhesion: [f64; 5],
    radius: f64,
    start_position: f64,
    start_time: f64,
}

/// Energies in J while accumulating.
#[derive(Debug, Clone, Default)]
struct EnergyJ {
    regen_battery: f64,
    friction_front: f64,
    friction_rear: f64,
    motor_braking: f64,
    braking_force_work: f64,
    kinetic_drop: f64,
    aero: f64,
    rolling: f64,
    grade: f64,
    slip: f64,
    standstill_clamp: f64,
    wheel_hold: f64,
    traction_battery: f64,
    battery_net: f64,
    motor_wheel_net: f64,
}

impl Metrics {
    /// Starts at state `s` of `plant`.
    pub fn new(plant: &Plant, s: &PlantState) -> Self {
        Self {
            e: EnergyJ::default(),
            soc_start: s.soc,
            kin_start: plant.kinetic_energy(s),
            rot_start: plant.rotational_energy(s),
            sq_err_sum: 0.0,
            err_count: 0,
            max_err: 0.0,
            motor_brake_max: 0.0,
            torque_variation: 0.0,
            last_motor_cmd: 0.0,
            slip_min: [0.0, 0.0],
            slip_violation_s: 0.0,
            wheel_lock_s: 0.0,
            slip_limit: plant.slip_limit(),
            adhesion: [0.0; 5],
            radius: plant.tire_radius_m,
            start_position: s.position_m,
            start_time: s.time_s,
        }
    }

    /// Adds one control period's tracking error (m/s) and motor braking command (N·m, ≤ 0).
    pub fn control_period(&mut self, speed_error_mps: f64, motor_brake_cmd_nm: f64) {
        self.sq_err_sum += speed_error_mps * speed_error_mps;
        self.err_count += 1;
        self.max_err = self.max_err.max(speed_error_mps.abs());
        self.torque_variation += (motor_brake_cmd_nm - self.last_motor_cmd).abs();
        self.last_motor_cmd = motor_brake_cmd_nm;
    }

    /// Adds one plant step of length `dt` that ended in state `s`; `braking` when T_total > 0;
    /// `slip_limit` is the current road's s_max (a μ-jump changes it).
    #[allow(clippy::too_many_arguments)]
    pub fn plant_step(
        &mut self,
        o: &StepOutputs,
        s: &PlantState,
        kin_before: f64,
        kin_after: f64,
        braking: bool,
        slip_limit: f64,
        dt: f64,
    ) {
        self.slip_limit = slip_limit;
        let e = &mut self.e;
        if braking {
            e.regen_battery += (-o.electrical_power_w).max(0.0) * dt;
            e.braking_force_work += (-(o.tire_force_n[0] + o.tire_force_n[1])).max(0.0) * o.v_mean_mps * dt;
        }
        e.traction_battery += o.electrical_power_w.max(0.0) * dt;
        e.battery_net += o.electrical_power_w * dt;
        e.friction_front += o.power_friction_front_w * dt;
        e.friction_rear += o.power_friction_rear_w * dt;
        e.motor_braking += (-o.power_motor_wheel_w).max(0.0) * dt;
        e.motor_wheel_net += o.power_motor_wheel_w * dt;
        e.aero += o.power_aero_w * dt;
        e.rolling += o.power_rolling_w * dt;
        e.grade += o.power_grade_w * dt;
        e.slip += o.power_slip_w * dt;
        e.standstill_clamp += o.power_standstill_clamp_w * dt;
        e.wheel_hold += o.power_wheel_hold_w * dt;
        e.kinetic_drop += (kin_before - kin_after).max(0.0);
        self.motor_brake_max = self.motor_brake_max.max(-o.motor_torque_nm);
        let z = -o.accel_mps2 / crate::units::G;
        if braking
            && s.v_mps > 1.0
            && (0.15..=0.8).contains(&z)
            && o.normal_force_n[0] > 0.0
            && o.normal_force_n[1] > 0.0
        {
            let f1 = -o.tire_force_n[0] / o.normal_force_n[0];
            let f2 = -o.tire_force_n[1] / o.normal_force_n[1];
            let a = &mut self.adhesion;
            a[0] += dt;
            a[1] += if f1 >= f2 { dt } else { 0.0 };
            a[2] += f1 * dt;
            a[3] += f2 * dt;
            a[4] += z * dt;
        }
        if s.v_mps > SLIP_SPEED_FLOOR_MPS {
            self.slip_min[0] = self.slip_min[0].min(o.slip[0]);
            self.slip_min[1] = self.slip_min[1].min(o.slip[1]);
            if o.slip[0] < -self.slip_limit {
                self.slip_violation_s += dt;
            }
            let free = s.v_mps / self.radius;
            if s.omega_front < 0.05 * free || s.omega_rear < 0.05 * free {
                self.wheel_lock_s += dt;
            }
        }
    }

    /// Running energies so far, kJ.
    pub fn running_energies_kj(&self) -> RunningEnergies {
        RunningEnergies {
            regen_battery_kj: j_to_kj(self.e.regen_battery),
            friction_kj: j_to_kj(self.e.friction_front + self.e.friction_rear),
            battery_net_kj: j_to_kj(self.e.battery_net),
        }
    }

    /// The summary at final state `s` of `plant`, with the rest of the run in `ctx`.
    pub fn finish(&self, plant: &Plant, s: &PlantState, ctx: RunContext) -> Summary {
        let e = &self.e;
        let kin_change = plant.kinetic_energy(s) - self.kin_start;
        let rot_change = plant.rotational_energy(s) - self.rot_start;
        let braking_total = e.friction_front + e.friction_rear + e.motor_braking;
        // SPEC §6: ∫T_m,wheel·ω₁ = ΔE_kin + ΔE_rot + E_aero + E_roll + E_grade + E_fric + E_slip
        // + what the integrator's constraints removed.
        let rhs_terms = [
            kin_change,
            rot_change,
            e.aero,
            e.rolling,
            e.grade,
            e.friction_front,
            e.friction_rear,
            e.slip,
            e.standstill_clamp,
            e.wheel_hold,
        ];
        let residual = e.motor_wheel_net - rhs_terms.iter().sum::<f64>();
        let largest = rhs_terms
            .iter()
            .chain([e.motor_wheel_net].iter())
            .fold(0.0_f64, |m, x| m.max(x.abs()));
        let rel = if largest > 0.0 { residual.abs() / largest } else { 0.0 };
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        let rates = RecoveryRates {
            battery_over_wheel_braking: ratio(e.regen_battery, braking_total),
            battery_over_kinetic_drop: ratio(e.regen_battery, e.kinetic_drop),
            motor_share_of_wheel_braking: ratio(e.motor_braking, braking_total),
            battery_in_over_out: ratio(e.regen_battery, e.traction_battery),
            battery_over_cycle_braking_demand: ratio(j_to_kj(e.regen_battery), ctx.cycle_braking_demand_kj),
        };
        let distance_km = (s.position_m - self.start_position) / 1000.0;
        let warnings = warnings(ctx.controller.as_ref());
        Summary {
            schema_version: SCHEMA_VERSION,
            strategy: ctx.strategy,
            scenario: ctx.scenario,
            cycle: ctx.cycle,
            road: ctx.road,
            duration_s: s.time_s - self.start_time,
            distance_km,
            // 1 Wh = 3.6 kJ.
            consumption_wh_per_km: if distance_km > 0.0 {
                j_to_kj(e.battery_net) / 3.6 / distance_km
            } else {
                0.0
            },
            energy_kj: EnergyKj {
                regen_battery: j_to_kj(e.regen_battery),
                braking_total: j_to_kj(braking_total),
                friction_front: j_to_kj(e.friction_front),
                friction_rear: j_to_kj(e.friction_rear),
                motor_braking: j_to_kj(e.motor_braking),
                braking_force_work: j_to_kj(e.braking_force_work),
                kinetic_drop: j_to_kj(e.kinetic_drop),
                aero: j_to_kj(e.aero),
                rolling: j_to_kj(e.rolling),
                grade: j_to_kj(e.grade),
                slip: j_to_kj(e.slip),
                standstill_clamp: j_to_kj(e.standstill_clamp),
                wheel_hold: j_to_kj(e.wheel_hold),
                traction_battery: j_to_kj(e.traction_battery),
                battery_net: j_to_kj(e.battery_net),
                motor_wheel_net: j_to_kj(e.motor_wheel_net),
                kinetic_change: j_to_kj(kin_change),
                rotational_change: j_to_kj(rot_change),
                cycle_braking_demand: ctx.cycle_braking_demand_kj,
            },
            recovery_rate: rates.battery_over_wheel_braking,
            recovery_rates: rates,
            soc_start: self.soc_start,
            soc_end: s.soc,
            speed_rmse_kmh: mps_to_kmh(if self.err_count > 0 {
                (self.sq_err_sum / self.err_count as f64).sqrt()
            } else {
                0.0
            }),
            speed_max_error_kmh: mps_to_kmh(self.max_err),
            motor_brake_torque_max_nm: self.motor_brake_max.max(0.0),
            torque_variation_nm: self.torque_variation,
            slip_front_min: self.slip_min[0],
            slip_rear_min: self.slip_min[1],
            slip_violation_s: self.slip_violation_s,
            wheel_lock_s: self.wheel_lock_s,
            energy_balance_residual_kj: j_to_kj(residual),
            energy_balance_rel_error: rel,
            slip_limit: self.slip_limit,
            adhesion: {
                let a = &self.adhesion;
                let mean = |x: f64| if a[0] > 0.0 { x / a[0] } else { 0.0 };
                AdhesionUse {
                    time_in_range_s: a[0],
                    front_above_rear_share: if a[0] > 0.0 { a[1] / a[0] } else { 1.0 },
                    front_mean: mean(a[2]),
                    rear_mean: mean(a[3]),
                    braking_rate_mean: mean(a[4]),
                }
            },
            stop: ctx.stop,
            braking_quality: ctx.braking_quality,
            faults: ctx.faults,
            controller: ctx.controller,
            drive_quality: ctx.drive_quality,
            warnings,
            provenance: ctx.provenance,
            timing: ctx.timing,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};

    /// A context with names only (no stop, faults or controller).
    fn context() -> RunContext {
        let car = VehicleConfig::default();
        let settings = crate::settings::SimSettings::default();
        RunContext {
            strategy: "hand".into(),
            scenario: None,
            cycle: "hand-made steps".into(),
            road: "dry".into(),
            stop: None,
            faults: Vec::new(),
            braking_quality: BrakingQuality::default(),
            controller: None,
            drive_quality: None,
            cycle_braking_demand_kj: 0.0,
            provenance: Provenance::new(&car, &car, Road::Dry, &settings, None),
            timing: Timing::default(),
        }
    }

    /// Two hand-made plant steps and three control periods through the accumulator: every
    /// summary figure against its hand value (kJ = J / 1000; speeds in km/h = 3.6·m/s).
    #[test]
    fn summary_figures_from_hand_made_steps_match_hand_values() {
        let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
        let mut s = plant.rolling_state(20.0, 0.8);
        let mut m = Metrics::new(&plant, &s);
        // Tracking errors 1, −2, 2 m/s: RMSE = √(9/3) = √3 m/s, max 2 m/s; motor braking
        // commands −10, −30, −20 N·m from 0: Σ|ΔT_m| = 10 + 20 + 10 = 40 N·m.
        m.control_period(1.0, -10.0);
        m.control_period(-2.0, -30.0);
        m.control_period(2.0, -20.0);
        // A braking step of 0.5 s (not 1 s: `* dt` must differ from `/ dt`): charging 2 kW, friction 3 + 1 kW,
        // motor at the wheel −5 kW, drag 0.4 kW, rolling 0.3 kW, slip 0.2 kW, constraints
        // 0.01 + 0.02 kW; tyre forces −600 and −200 N at v̄ = 19.5 m/s; a = −2 m/s² (z = 0.204).
        let braking = StepOutputs {
            electrical_power_w: -2000.0,
            power_friction_front_w: 3000.0,
            power_friction_rear_w: 1000.0,
            power_motor_wheel_w: -5000.0,
            power_aero_w: 400.0,
            power_rolling_w: 300.0,
            power_grade_w: 50.0,
            power_slip_w: 200.0,
            power_standstill_clamp_w: 10.0,
            power_wheel_hold_w: 20.0,
            tire_force_n: [-600.0, -200.0],
            normal_force_n: [10_000.0, 5_000.0],
            v_mean_mps: 19.5,
            accel_mps2: -2.0,
            motor_torque_nm: -80.0,
            slip: [-0.05, -0.02],
            ..StepOutputs::default()
        };
        s.v_mps = 19.0;
        s.omega_front = 19.0 / plant.tire_radius_m;
        s.omega_rear = s.omega_front;
        m.plant_step(&braking, &s, 1000.0, 900.0, true, 0.15, 0.5);
        // A driving step: 6 kW out of the battery, motor +4 kW at the wheel; slip beyond the
        // limit (−0.2 < −0.15) and a front wheel below 5 % of free rolling: both count 0.5 s.
        let driving = StepOutputs {
            electrical_power_w: 6000.0,
            power_motor_wheel_w: 4000.0,
            motor_torque_nm: 50.0,
            slip: [-0.2, 0.01],
            accel_mps2: 0.5,
            ..StepOutputs::default()
        };
        s.omega_front = 0.01 * s.v_mps / plant.tire_radius_m;
        m.plant_step(&driving, &s, 900.0, 950.0, false, 0.15, 0.5);
        // Steps that must not count as adhesion use (each 0.5 s, no power, no force): no
        // braking; v of exactly 1 m/s; z = 0.9 beyond ECE R13-H's range; an unloaded axle.
        let rolling_at = |v: f64| plant.rolling_state(v, s.soc);
        let in_range = StepOutputs {
            accel_mps2: -2.0,
            normal_force_n: [10_000.0, 5_000.0],
            ..StepOutputs::default()
        };
        let (kin_s, fast) = (plant.kinetic_energy(&s), rolling_at(19.0));
        for (o, state, braking) in [
            (in_range, fast, false),
            (in_range, rolling_at(1.0), true),
            (
                StepOutputs {
                    accel_mps2: -0.9 * crate::units::G,
                    ..in_range
                },
                fast,
                true,
            ),
            (
                StepOutputs {
                    normal_force_n: [0.0, 5_000.0],
                    ..in_range
                },
                fast,
                true,
            ),
            (
                StepOutputs {
                    normal_force_n: [10_000.0, 0.0],
                    ..in_range
                },
                fast,
                true,
            ),
        ] {
            m.plant_step(&o, &state, kin_s, kin_s, braking, 0.15, 0.5);
        }
        s.time_s = 1.0;
        s.position_m = 25.0;
        s.soc = 0.79;
        let out = m.finish(&plant, &s, context());
        let e = &out.energy_kj;
        let near = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{what}: {a} vs {b}");
        near(out.speed_rmse_kmh, 3f64.sqrt() * 3.6, "RMSE");
        near(out.speed_max_error_kmh, 2.0 * 3.6, "max error");
        near(out.torque_variation_nm, 40.0, "torque variation");
        near(out.motor_brake_torque_max_nm, 80.0, "peak motor brake torque");
        near(e.regen_battery, 1.0, "E_reg");
        near(e.traction_battery, 3.0, "battery out");
        near(e.friction_front, 1.5, "friction front");
        near(e.friction_rear, 0.5, "friction rear");
        near(e.motor_braking, 2.5, "motor braking");
        near(e.braking_total, 4.5, "E_brk");
        near(e.motor_wheel_net, -0.5, "motor net");
        near(e.aero, 0.2, "aero");
        near(e.rolling, 0.15, "rolling");
        near(e.grade, 0.025, "grade");
        near(e.slip, 0.1, "slip");
        near(e.standstill_clamp, 0.005, "standstill");
        near(e.wheel_hold, 0.01, "wheel hold");
        near(e.braking_force_work, 0.5 * 800.0 * 19.5 / 1000.0, "∫F·u_a");
        near(e.kinetic_drop, 0.1, "kinetic drop (only the decrease counts)");
        near(out.recovery_rates.battery_over_wheel_braking, 2.0 / 9.0, "η_reg");
        near(out.recovery_rate, 2.0 / 9.0, "recovery_rate");
        near(out.recovery_rates.battery_over_kinetic_drop, 10.0, "(b)");
        near(out.recovery_rates.motor_share_of_wheel_braking, 5.0 / 9.0, "(c)");
        near(out.recovery_rates.battery_in_over_out, 2.0 / 6.0, "(d)");
        near(out.slip_front_min, -0.2, "front slip min");
        near(out.slip_rear_min, -0.02, "rear slip min");
        near(out.slip_violation_s, 0.5, "slip violation");
        near(out.wheel_lock_s, 0.5, "wheel lock");
        near(out.soc_start, 0.8, "SOC start");
        // The audit: ΔE_kin, ΔE_rot from the states; residual = motor net − Σ the rest.
        let kin = plant.kinetic_energy(&s) - plant.kinetic_energy(&plant.rolling_state(20.0, 0.8));
        let rot = plant.rotational_energy(&s) - plant.rotational_energy(&plant.rolling_state(20.0, 0.8));
        near(e.kinetic_change, kin / 1000.0, "ΔE_kin");
        near(e.rotational_change, rot / 1000.0, "ΔE_rot");
        let rest = (kin + rot) / 1000.0 + 0.5 * (0.4 + 0.3 + 0.05 + 3.0 + 1.0 + 0.2 + 0.01 + 0.02);
        near(out.energy_balance_residual_kj, -0.5 - rest, "residual");
        let largest = [kin / 1000.0, rot / 1000.0, 1.5, 0.5]
            .iter()
            .fold(0.5f64, |a, b| a.max(b.abs()));
        near(
            out.energy_balance_rel_error,
            (0.5 + rest).abs() / largest,
            "relative residual",
        );
        // Adhesion use (ECE R13-H range z ∈ [0.15, 0.8]): only the braking step, f₁ = 0.06 ≥ f₂ = 0.04.
        let a = &out.adhesion;
        near(a.time_in_range_s, 0.5, "time in range");
        near(a.front_above_rear_share, 1.0, "front above rear");
        near(a.front_mean, 0.06, "f1");
        near(a.rear_mean, 0.04, "f2");
        near(a.braking_rate_mean, 2.0 / crate::units::G, "z");
        near(out.duration_s, 1.0, "duration");
        near(out.distance_km, 0.025, "distance");
        near(out.soc_end, 0.79, "SOC end");
        near(out.slip_limit, 0.15, "slip limit");
    }

    /// The guards and the boundaries the hand-made run above does not reach: a run that
    /// starts at t = 3 s and x = 100 m (durations and distances are differences), the battery's
    /// net energy and the consumption from it, the running energies, a rear wheel that locks
    /// alone, and the documented strictness of each threshold: slip exactly at −s_max is no
    /// violation, a wheel exactly at 5 % of free rolling no lock, a step at exactly v_ε not
    /// counted in the minimum slips.
    #[test]
    fn boundaries_a_rear_lock_and_a_run_that_starts_late_count_as_documented() {
        let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
        let r = plant.tire_radius_m;
        let mut s = plant.rolling_state(19.0, 0.8);
        s.time_s = 3.0;
        s.position_m = 100.0;
        let mut m = Metrics::new(&plant, &s);
        // A: braking 0.5 s, charging 2 kW, friction 3 + 1 kW, front slip exactly −0.15 and
        // both wheels exactly at 5 % of free rolling; f₁ = 100/10 000 = 0.01 < f₂ = 200/5 000 =
        // 0.04 at z = 0.204.
        let a = StepOutputs {
            electrical_power_w: -2000.0,
            power_friction_front_w: 3000.0,
            power_friction_rear_w: 1000.0,
            tire_force_n: [-100.0, -200.0],
            normal_force_n: [10_000.0, 5_000.0],
            accel_mps2: -2.0,
            slip: [-0.15, -0.02],
            ..StepOutputs::default()
        };
        s.omega_front = 0.05 * (s.v_mps / r);
        s.omega_rear = s.omega_front;
        m.plant_step(&a, &s, 1000.0, 1000.0, true, 0.15, 0.5);
        // B: braking 0.5 s, 1 kW out of the battery, the rear wheel at 1 % of free rolling (a
        // lock), f₁ = 0.06 ≥ f₂ = 0.04.
        let b = StepOutputs {
            electrical_power_w: 1000.0,
            tire_force_n: [-600.0, -200.0],
            slip: [-0.05, -0.99],
            ..a
        };
        s.omega_front = s.v_mps / r;
        s.omega_rear = 0.01 * s.v_mps / r;
        m.plant_step(&b, &s, 1000.0, 1000.0, true, 0.15, 0.5);
        // C: coasting at exactly v_ε with slips of −0.9: not counted in the minimum slips.
        let mut slow = plant.rolling_state(SLIP_SPEED_FLOOR_MPS, s.soc);
        slow.omega_front = 0.0;
        slow.omega_rear = 0.0;
        let c = StepOutputs {
            slip: [-0.9, -0.9],
            ..StepOutputs::default()
        };
        m.plant_step(&c, &slow, 0.0, 0.0, false, 0.15, 0.5);
        let running = m.running_energies_kj();
        let near = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{what}: {a} vs {b}");
        near(running.regen_battery_kj, 1.0, "running E_reg");
        near(running.friction_kj, 2.0 * (3.0 + 1.0) * 0.5, "running friction");
        near(running.battery_net_kj, (-2.0 + 1.0) * 0.5, "running battery net");
        s.time_s = 4.0;
        s.position_m = 125.0;
        let out = m.finish(&plant, &s, context());
        near(out.duration_s, 1.0, "duration");
        near(out.distance_km, 0.025, "distance");
        near(out.energy_kj.battery_net, -0.5, "battery net");
        // −0.5 kJ = −0.5/3.6 Wh over 0.025 km.
        near(out.consumption_wh_per_km, -0.5 / 3.6 / 0.025, "consumption");
        near(out.slip_violation_s, 0.0, "slip exactly at the limit");
        near(out.wheel_lock_s, 0.5, "rear lock only");
        near(out.slip_front_min, -0.15, "front slip min (the v_ε step not counted)");
        near(out.slip_rear_min, -0.99, "rear slip min");
        near(out.adhesion.time_in_range_s, 1.0, "time in range");
        near(out.adhesion.front_above_rear_share, 0.5, "front above rear in B only");
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
    }

    /// A run with no step at all: every ratio and mean is 0 (the share of front-first
    /// adhesion 1, vacuously), none is NaN.
    #[test]
    fn a_run_without_steps_reports_zeros_not_nan() {
        let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
        let s = plant.rolling_state(10.0, 0.5);
        let out = Metrics::new(&plant, &s).finish(&plant, &s, context());
        assert_eq!(out.energy_balance_rel_error, 0.0);
        assert_eq!(out.recovery_rate, 0.0);
        let r = &out.recovery_rates;
        for x in [
            r.battery_over_kinetic_drop,
            r.motor_share_of_wheel_braking,
            r.battery_in_over_out,
            r.battery_over_cycle_braking_demand,
        ] {
            assert_eq!(x, 0.0);
        }
        assert_eq!(out.consumption_wh_per_km, 0.0);
        assert_eq!(out.speed_rmse_kmh, 0.0);
        let a = &out.adhesion;
        assert_eq!((a.front_mean, a.rear_mean, a.braking_rate_mean), (0.0, 0.0, 0.0));
        assert_eq!(a.front_above_rear_share, 1.0);
        let json = serde_json::to_string(&out).unwrap();
        assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
    }

    /// A controller that fell back is a warning with its counts; none without fallbacks.
    #[test]
    fn fallbacks_are_a_warning_with_their_counts() {
        assert!(warnings(None).is_empty());
        let mut c = ControllerStats::default();
        assert!(warnings(Some(&c)).is_empty());
        c.fallbacks = 3;
        c.fallbacks_friction_only = 1;
        c.status_counts.max_iterations = 2;
        c.status_counts.out_of_time = 1;
        c.starved_periods = 1;
        c.status_counts.not_finite = 0;
        let w = warnings(Some(&c));
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("the controller fell back in 3 braking periods (1 of them to friction only): 2 solves hit the iteration budget, 0 the time budget (1 starved of compute time), 0 had a failed line search, 0 a non-finite result"),
            "{}",
            w[0]
        );
        // More starved periods than out-of-time solves (never counted so, but u64): no panic.
        c.starved_periods = 5;
        assert!(warnings(Some(&c))[0].contains("0 the time budget (5 starved"));
    }
}
