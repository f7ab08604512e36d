//! Drive quality of a cycle run (SPEC §6) and the cycle's own kinematic braking demand.
//!
//! # SAE J2951 ratings
//!
//! SAE J2951_201111, *Drive Quality Evaluation for Chassis Dynamometer Testing* (SAE
//! International, 2011), rates how a driven speed trace `d` departs from the target schedule `t`
//! by the energy the trace asks of the car. The formulas below are the standard's as restated in
//! US EPA's implementation `REVS_SAEJ2951.m` of its ALPHA/REVS test-data tools (public MATLAB,
//! e.g. github.com/kevinanewman/ATAB_test_data_processors, `MATLAB_COMMON/functions/`) and in
//! TN-Lab's guide "Drive Quality Evaluation for Chassis Dynamometer Testing: a Guide to SAE
//! J2951" (tnlab.org); the numbering (1)–(9) is ours.
//!
//! Both traces are evaluated on one 10 Hz grid, Δt = 0.1 s (J2951 evaluates at 10 Hz):
//!
//! 1. *Sampling.* The closed loop feeds (time, target, actual) once per control period (10 ms);
//!    [`DriveQualityMeter`] interpolates linearly onto t₀ + k·Δt (t₀ the first time fed), i.e.
//!    it keeps every tenth 10 ms sample. The grid ends at the last time fed.
//! 2. *Smoothing.* Each speed is smoothed twice by the centred 5-point moving average
//!    v̄ᵢ = (vᵢ₋₂ + … + vᵢ₊₂)/5, as in EPA's implementation. At the two samples at each end the
//!    window shrinks symmetrically (3 points, then 1), so constants and ramps pass unchanged;
//!    EPA's code sets those samples to 0 instead, which is the same for traces that start and end
//!    with 0.4 s at standstill (every embedded cycle).
//! 3. *Truncation.* Smoothed speeds ≤ 0.03 m/s count as 0 (each trace by its own speed).
//! 4. *Differencing.* aᵢ = (vᵢ₊₁ − vᵢ₋₁)/(2Δt), m/s², central; a = 0 at the first and last sample.
//! 5. *Distance.* dᵢ = vᵢ·Δt, m, for every sample but the first (rectangle rule, EPA's); D = Σdᵢ.
//! 6. *Forces.* Road load F_RL(v) = A + B·v + C·v², N, with this car's own coefficients
//!    ([`RoadLoad`]: A = f_r·m·g·cosθ + m·g·sinθ, B = 0, C = ½ρC_dA_F; SPEC §3, paper eq. 2) and
//!    inertia force F_I = m_eff·a, N, with the equivalent inertia mass
//!    m_eff = m + (J_front + J_rear)/R_t² as the driver computes it (J2951 uses the dynamometer's
//!    equivalent test mass; EPA's code takes 1.015 × ETW).
//! 7. *Work.* Cycle energy CE = Σ max(0, F_RL + F_I)·dᵢ (the propulsive work, J), inertial
//!    work IW = Σ_{F_I > 0} F_I·dᵢ (J), absolute speed change ASC = Σ|aᵢ|·Δt (m/s).
//! 8. *Ratings*, % of the target's value: ER = (CE_d − CE_t)/CE_t, DR = (D_d − D_t)/D_t,
//!    ASCR = (ASC_d − ASC_t)/ASC_t, IWR = (IW_d − IW_t)/IW_t, and
//!    EER = 1 − (1 + DR)/(1 + ER) (energy per distance; > 0: the drive used more).
//! 9. *RMSSE* = √(mean over all samples of (v̄_d − v̄_t)²), reported in km/h (J2951 quotes mph).
//!
//! A rating whose target value is 0 (no inertial work in a constant-speed trace, an empty trace)
//! is reported as 0: no NaN or infinity leaves this module.
//!
//! # Speed tolerance band
//!
//! The US dynamometer schedules bound the driven speed at time t by the target trace within
//! 1 s of t: upper limit 2 mph above the highest point of the trace within 1 s, lower limit
//! 2 mph below the lowest (40 CFR 86.115-78(b), 40 CFR 600.109-08(b)(2)); UN GTR 15 (WLTP) uses
//! the same construction with ±2.0 km/h, which SPEC §6 asks for. On the unsmoothed 10 Hz grid,
//! sample i is outside when v_d,i > max{v_t,j : |j − i|·Δt ≤ 1 s} + 2 km/h or
//! v_d,i < min{…} − 2 km/h; each such sample counts Δt = 0.1 s. The extremes of a trace joined by
//! straight lines are at its breakpoints, so the window's min/max is exact when the breakpoints
//! lie on the grid (whole seconds for the embedded cycles). The regulations' leeway for
//! excursions shorter than 2 s is not applied: every excursion counts.
//!
//! # Kinematic braking demand of a cycle
//!
//! [`cycle_braking_demand_j`]: the braking energy the trace itself asks of the car at its wheels,
//! E_brk,cycle = ∫ max(0, −(m_eff·a + F_aero + F_roll + F_grade))·v dt over the trace as the plant
//! sees it ([`Cycle::speed_at`]: straight lines between samples), SPEC §6. It is integrated
//! exactly, segment by segment (see the function).

use crate::cycle::Cycle;
use crate::plant::Plant;
use crate::units::{j_to_kj, mps_to_kmh, G};
use serde::Serialize;

/// J2951 sampling period Δt, s (10 Hz).
pub const SAMPLE_PERIOD_S: f64 = 0.1;
/// Half-width of the tolerance band in speed, km/h (SPEC §6; GTR 15; 2 mph in 40 CFR 86.115-78).
pub const BAND_SPEED_KMH: f64 = 2.0;
/// Half-width of the tolerance band in time, s.
pub const BAND_TIME_S: f64 = 1.0;
/// Smoothed speeds at or below this count as standstill, m/s (J2951 step 3).
const STANDSTILL_MPS: f64 = 0.03;
/// Samples of the 10 Hz grid within the band's time half-width.
const BAND_SAMPLES: usize = 10;
/// Slack for "on the band's edge counts as inside", km/h (floating-point rounding only).
const BAND_SLACK_KMH: f64 = 1e-9;

/// The car's road load and inertia as J2951 needs them (coefficients in SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadLoad {
    /// Equivalent inertia mass m_eff = m + (J_front + J_rear)/R_t², kg.
    pub mass_eff_kg: f64,
    /// A: speed-independent road load f_r·m·g·cosθ + m·g·sinθ, N.
    pub a_n: f64,
    /// B: road load per unit speed, N/(m/s) (0 for this car's model).
    pub b_n_per_mps: f64,
    /// C: aerodynamic coefficient ½ρC_dA_F, N/(m/s)².
    pub c_n_per_mps2: f64,
}

impl RoadLoad {
    /// The road load of the car as the vehicle model `m` describes it (the driver's
    /// knowledge of the car), as [`RoadLoad::from_plant`].
    pub fn from_model(m: &crate::vehicle_model::VehicleModel) -> Self {
        let b = &m.body();
        let r = m.tire_radius_m();
        Self {
            mass_eff_kg: b.mass_kg + (m.inertia_front() + m.inertia_rear()) / (r * r),
            a_n: b.rolling_resistance * b.mass_kg * G * b.grade_rad.cos() + b.grade_force(),
            b_n_per_mps: 0.0,
            c_n_per_mps2: b.aero_coeff,
        }
    }

    /// The road load of the car `plant` models (SPEC §3: paper eq. 2 drag, rolling resistance
    /// f_r·m·g·cosθ, grade m·g·sinθ) and its effective mass, as in `driver.rs`.
    pub fn from_plant(plant: &Plant) -> Self {
        let b = &plant.body;
        let r = plant.tire_radius_m;
        Self {
            mass_eff_kg: b.mass_kg + (plant.inertia_front + plant.inertia_rear) / (r * r),
            a_n: b.rolling_resistance * b.mass_kg * G * b.grade_rad.cos() + b.grade_force(),
            b_n_per_mps: 0.0,
            c_n_per_mps2: b.aero_coeff,
        }
    }

    /// F_RL(v) = A + B·v + C·v², N (J2951 step 6).
    pub fn force_n(&self, v_mps: f64) -> f64 {
        self.a_n + self.b_n_per_mps * v_mps + self.c_n_per_mps2 * v_mps * v_mps
    }
}

/// SAE J2951 drive-quality ratings of one run, with the totals they come from, and the speed
/// tolerance band (module docs). Ratings are % of the target's value; 0 where the target's
/// value is 0.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct DriveQuality {
    /// ER, energy rating: (CE_driven − CE_target)/CE_target, %.
    pub er_pct: f64,
    /// DR, distance rating: (D_driven − D_target)/D_target, %.
    pub dr_pct: f64,
    /// EER, energy economy rating: 1 − (1 + DR)/(1 + ER), %.
    pub eer_pct: f64,
    /// ASCR, absolute speed change rating: (ASC_driven − ASC_target)/ASC_target, %.
    pub ascr_pct: f64,
    /// IWR, inertial work rating: (IW_driven − IW_target)/IW_target, %.
    pub iwr_pct: f64,
    /// RMSSE, root-mean-square speed error over the 10 Hz samples, km/h.
    pub rmsse_kmh: f64,
    /// CE of the target trace (propulsive work), kJ.
    pub cycle_energy_target_kj: f64,
    /// CE of the driven trace, kJ.
    pub cycle_energy_driven_kj: f64,
    /// Distance D of the target trace, m.
    pub distance_target_m: f64,
    /// Distance D of the driven trace, m.
    pub distance_driven_m: f64,
    /// Inertial work IW of the target trace, kJ.
    pub inertial_work_target_kj: f64,
    /// Inertial work IW of the driven trace, kJ.
    pub inertial_work_driven_kj: f64,
    /// Absolute speed change ASC of the target trace, m/s.
    pub absolute_speed_change_target_mps: f64,
    /// Absolute speed change ASC of the driven trace, m/s.
    pub absolute_speed_change_driven_mps: f64,
    /// Time outside the ±2 km/h, ±1 s tolerance band, s (10 Hz samples × 0.1 s).
    pub time_outside_band_s: f64,
    /// Largest distance of the driven speed outside the band, km/h (0 if always inside).
    pub band_violation_max_kmh: f64,
    /// Number of 10 Hz samples rated.
    pub samples: usize,
}

/// Streaming J2951 meter: fed once per control period, it resamples to 10 Hz (module docs,
/// step 1) and keeps the 10 Hz samples (16 bytes per 0.1 s, never more with a finer feed).
#[derive(Debug, Clone)]
pub struct DriveQualityMeter {
    road: RoadLoad,
    t0: f64,
    /// Last sample fed: (time s, target m/s, driven m/s).
    last: Option<(f64, f64, f64)>,
    /// Index of the next grid point t₀ + k·Δt to emit.
    next_k: u64,
    target: Vec<f64>,
    driven: Vec<f64>,
}

impl DriveQualityMeter {
    /// A meter rating with the road load and inertia `road`.
    pub fn new(road: RoadLoad) -> Self {
        Self {
            road,
            t0: 0.0,
            last: None,
            next_k: 0,
            target: Vec::new(),
            driven: Vec::new(),
        }
    }

    /// Adds the target and driven speed (m/s) at time `t` (s). Samples that are not finite or
    /// do not advance in time are ignored.
    pub fn push(&mut self, t: f64, target_mps: f64, driven_mps: f64) {
        if !(t.is_finite() && target_mps.is_finite() && driven_mps.is_finite()) {
            return;
        }
        let Some((t_prev, vt_prev, vd_prev)) = self.last else {
            self.t0 = t;
            self.last = Some((t, target_mps, driven_mps));
            self.target.push(target_mps);
            self.driven.push(driven_mps);
            self.next_k = 1;
            return;
        };
        if t <= t_prev {
            return;
        }
        loop {
            let tk = self.t0 + self.next_k as f64 * SAMPLE_PERIOD_S;
            // A grid point within rounding of `t` is taken at `t`.
            if tk > t + 1e-9 {
                break;
            }
            let f = ((tk - t_prev) / (t - t_prev)).clamp(0.0, 1.0);
            self.target.push(vt_prev + f * (target_mps - vt_prev));
            self.driven.push(vd_prev + f * (driven_mps - vd_prev));
            self.next_k += 1;
        }
        self.last = Some((t, target_mps, driven_mps));
    }

    /// The 10 Hz samples so far: (target, driven), m/s.
    pub fn samples(&self) -> (&[f64], &[f64]) {
        (&self.target, &self.driven)
    }

    /// The ratings of everything fed so far.
    pub fn finish(&self) -> DriveQuality {
        drive_quality_10hz(&self.road, &self.target, &self.driven)
    }
}

/// The ratings of a driven trace against its target, both sampled at the times `time_s` (s,
/// increasing, any spacing), speeds in m/s: resampled to 10 Hz as the meter does. Extra
/// elements of the longer slices are ignored.
pub fn drive_quality(road: &RoadLoad, time_s: &[f64], target_mps: &[f64], driven_mps: &[f64]) -> DriveQuality {
    let mut m = DriveQualityMeter::new(*road);
    for ((&t, &vt), &vd) in time_s.iter().zip(target_mps).zip(driven_mps) {
        m.push(t, vt, vd);
    }
    m.finish()
}

/// The ratings of a driven trace against its target, both already on the 10 Hz grid (m/s,
/// sample i at t₀ + i·0.1 s); the longer slice is cut to the shorter.
pub fn drive_quality_10hz(road: &RoadLoad, target_mps: &[f64], driven_mps: &[f64]) -> DriveQuality {
    let n = target_mps.len().min(driven_mps.len());
    let (target, driven) = (&target_mps[..n], &driven_mps[..n]);
    let (time_outside_band_s, band_violation_max_kmh) = band(target, driven);
    let t = TraceWork::of(road, target);
    let d = TraceWork::of(road, driven);
    let rmsse = if n > 0 {
        let sq: f64 = t.speed.iter().zip(&d.speed).map(|(a, b)| (b - a) * (b - a)).sum();
        (sq / n as f64).sqrt()
    } else {
        0.0
    };
    let er = rating(d.cycle_energy, t.cycle_energy);
    let dr = rating(d.distance, t.distance);
    // EER = 1 − (1 + DR)/(1 + ER), in % (step 8); 0 if the driven trace used no energy.
    let eer = if 100.0 + er > 0.0 {
        100.0 * (1.0 - (100.0 + dr) / (100.0 + er))
    } else {
        0.0
    };
    DriveQuality {
        er_pct: er,
        dr_pct: dr,
        eer_pct: eer,
        ascr_pct: rating(d.abs_speed_change, t.abs_speed_change),
        iwr_pct: rating(d.inertial_work, t.inertial_work),
        rmsse_kmh: mps_to_kmh(rmsse),
        cycle_energy_target_kj: j_to_kj(t.cycle_energy),
        cycle_energy_driven_kj: j_to_kj(d.cycle_energy),
        distance_target_m: t.distance,
        distance_driven_m: d.distance,
        inertial_work_target_kj: j_to_kj(t.inertial_work),
        inertial_work_driven_kj: j_to_kj(d.inertial_work),
        absolute_speed_change_target_mps: t.abs_speed_change,
        absolute_speed_change_driven_mps: d.abs_speed_change,
        time_outside_band_s,
        band_violation_max_kmh,
        samples: n,
    }
}

/// (driven − target)/target in %, 0 where the target is not positive or the result would not
/// be finite (J2951 step 8).
fn rating(driven: f64, target: f64) -> f64 {
    let r = 100.0 * (driven - target) / target;
    if target > 0.0 && r.is_finite() {
        r
    } else {
        0.0
    }
}

/// J2951 steps 2–7 for one 10 Hz trace.
struct TraceWork {
    /// Smoothed, truncated speed, m/s.
    speed: Vec<f64>,
    /// CE, J.
    cycle_energy: f64,
    /// D, m.
    distance: f64,
    /// IW, J.
    inertial_work: f64,
    /// ASC, m/s.
    abs_speed_change: f64,
}

impl TraceWork {
    fn of(road: &RoadLoad, v: &[f64]) -> Self {
        let mut speed = moving_average_5(&moving_average_5(v));
        for s in &mut speed {
            if *s <= STANDSTILL_MPS {
                *s = 0.0;
            }
        }
        let n = speed.len();
        let dt = SAMPLE_PERIOD_S;
        let (mut ce, mut dist, mut iw, mut asc) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let a = if i >= 1 && i + 1 < n {
                (speed[i + 1] - speed[i - 1]) / (2.0 * dt)
            } else {
                0.0
            };
            let d = if i >= 1 { speed[i] * dt } else { 0.0 };
            let f_inertia = road.mass_eff_kg * a;
            dist += d;
            ce += (road.force_n(speed[i]) + f_inertia).max(0.0) * d;
            if f_inertia > 0.0 {
                iw += f_inertia * d;
            }
            asc += a.abs() * dt;
        }
        Self {
            speed,
            cycle_energy: ce,
            distance: dist,
            inertial_work: iw,
            abs_speed_change: asc,
        }
    }
}

/// Centred 5-point moving average; the window shrinks symmetrically at the ends (step 2).
fn moving_average_5(v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let h = i.min(n - 1 - i).min(2);
            let w = &v[i - h..=i + h];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect()
}

/// (time outside the ±2 km/h, ±1 s band in s, largest excursion in km/h) on the raw 10 Hz
/// samples (module docs).
fn band(target: &[f64], driven: &[f64]) -> (f64, f64) {
    let n = target.len();
    let tol = BAND_SPEED_KMH + BAND_SLACK_KMH;
    let mut outside = 0usize;
    let mut worst = 0.0_f64;
    for i in 0..n {
        let w = &target[i.saturating_sub(BAND_SAMPLES)..(i + BAND_SAMPLES + 1).min(n)];
        let lo = w.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let v = driven[i];
        // How far beyond the trace's extremes within ±1 s, km/h (≤ 0 between them).
        let beyond = mps_to_kmh((v - hi).max(lo - v));
        if beyond > tol {
            outside += 1;
            worst = worst.max(beyond - BAND_SPEED_KMH);
        }
    }
    (outside as f64 * SAMPLE_PERIOD_S, worst)
}

/// The cycle's own kinematic braking demand for the car, J (SPEC §6):
/// E_brk,cycle = ∫ max(0, −(m_eff·a + F_RL(v)))·v dt over the trace joined by straight lines
/// ([`Cycle::speed_at`]), with F_RL = A + B·v + C·v² the car's road load ([`RoadLoad`]).
///
/// Exact integration: on a segment the acceleration a is constant and v(τ) = v₀ + a·τ is
/// linear, so the braking force −(m_eff·a + A + B·v + C·v²) is a quadratic in τ and the braking
/// power a cubic. The force is positive on at most one interval of τ, found from the roots of
/// the quadratic in v (C ≥ 0, v ≥ 0); there the cubic is integrated by 2-point Gauss–Legendre,
/// which is exact for cubics. The only error is rounding.
pub fn cycle_braking_demand_j(road: &RoadLoad, cycle: &Cycle) -> f64 {
    let (t, v) = (cycle.time_s(), cycle.speed_mps());
    let mut total = 0.0;
    for i in 0..t.len().saturating_sub(1) {
        total += segment_braking_j(road, v[i], v[i + 1], t[i + 1] - t[i]);
    }
    if total.is_finite() {
        total
    } else {
        0.0
    }
}

/// What a trace asks of the car's drive at its most demanding instant (can the car follow it?).
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct TractionUse {
    /// Largest ratio of the traction force the trace asks, m_eff·a + F_RL(v), to the motor's
    /// drive envelope at the wheels i_t·η_g·min(T_peak, P_peak/ω_m)/R_t, –.
    pub motor_share: f64,
    /// Trace time of that instant, s.
    pub motor_share_at_s: f64,
    /// Largest ratio of that force to the driven front axle's peak adhesion μ_peak·F_z1(a),
    /// with the load transfer of the acceleration (SPEC §3, paper eq. 3), –.
    pub adhesion_share: f64,
    /// Trace time of that instant, s.
    pub adhesion_share_at_s: f64,
    /// Largest traction power at the wheels the trace asks, (m_eff·a + F_RL)·v, kW.
    pub power_peak_kw: f64,
}

/// The trace's traction demand against the car's limits ([`TractionUse`]), evaluated at both
/// ends of every segment with the segment's acceleration (on a straight segment the demand is
/// largest at one end: force and power rise with v while accelerating). Battery discharge
/// limits are not included (they depend on the state of charge).
pub fn traction_use(plant: &Plant, cycle: &Cycle) -> TractionUse {
    let road = RoadLoad::from_plant(plant);
    let (_, mu_peak) = plant.tire.peak();
    let r = plant.tire_radius_m;
    let (t, v) = (cycle.time_s(), cycle.speed_mps());
    let mut u = TractionUse::default();
    for i in 0..t.len().saturating_sub(1) {
        let a = (v[i + 1] - v[i]) / (t[i + 1] - t[i]);
        for (tk, vk) in [(t[i], v[i]), (t[i + 1], v[i + 1])] {
            let f = road.mass_eff_kg * a + if vk > 0.0 { road.force_n(vk) } else { 0.0 };
            if f.is_nan() || f <= 0.0 {
                continue;
            }
            let envelope = plant.motor_wheel_torque(plant.motor.max_drive_torque(plant.gear_ratio * vk / r)) / r;
            let grip = mu_peak * plant.body.axle_loads(a).0;
            if envelope > 0.0 && f / envelope > u.motor_share {
                (u.motor_share, u.motor_share_at_s) = (f / envelope, tk);
            }
            if grip > 0.0 && f / grip > u.adhesion_share {
                (u.adhesion_share, u.adhesion_share_at_s) = (f / grip, tk);
            }
            u.power_peak_kw = u.power_peak_kw.max(f * vk / 1000.0);
        }
    }
    u
}

/// Braking energy of one straight segment from `v0` to `v1` (m/s) over `h` s, J.
fn segment_braking_j(road: &RoadLoad, v0: f64, v1: f64, h: f64) -> f64 {
    if h.is_nan() || h <= 0.0 {
        return 0.0;
    }
    let a = (v1 - v0) / h;
    // Braking where g(v) = C·v² + B·v + (A + m_eff·a) < 0: between the roots of g in v.
    let (c, b, k) = (road.c_n_per_mps2, road.b_n_per_mps, road.a_n + road.mass_eff_kg * a);
    let (v_lo, v_hi) = if c > 0.0 {
        let disc = b * b - 4.0 * c * k;
        if disc <= 0.0 {
            return 0.0;
        }
        let s = disc.sqrt();
        ((-b - s) / (2.0 * c), (-b + s) / (2.0 * c))
    } else if b > 0.0 {
        (f64::NEG_INFINITY, -k / b)
    } else if b < 0.0 {
        (-k / b, f64::INFINITY)
    } else if k < 0.0 {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        return 0.0;
    };
    // The τ interval in [0, h] where v(τ) lies in (v_lo, v_hi).
    let (ta, tb) = if a == 0.0 {
        if v0 > v_lo && v0 < v_hi {
            (0.0, h)
        } else {
            return 0.0;
        }
    } else {
        let t1 = (v_lo - v0) / a;
        let t2 = (v_hi - v0) / a;
        (t1.min(t2).max(0.0), t1.max(t2).min(h))
    };
    if tb.is_nan() || ta.is_nan() || tb <= ta {
        return 0.0;
    }
    let power = |tau: f64| {
        let v = v0 + a * tau;
        (-(road.mass_eff_kg * a + road.force_n(v)) * v).max(0.0)
    };
    let (mid, half) = (0.5 * (ta + tb), 0.5 * (tb - ta));
    let x = half / 3.0_f64.sqrt();
    half * (power(mid - x) + power(mid + x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn road() -> RoadLoad {
        RoadLoad {
            mass_eff_kg: 2000.0,
            a_n: 170.0,
            b_n_per_mps: 0.0,
            c_n_per_mps2: 0.42,
        }
    }

    /// `secs` seconds at 10 Hz from f(t).
    fn trace(secs: f64, f: impl Fn(f64) -> f64) -> Vec<f64> {
        let n = (secs / SAMPLE_PERIOD_S).round() as usize + 1;
        (0..n).map(|i| f(i as f64 * SAMPLE_PERIOD_S)).collect()
    }

    /// 0 for 5 s, up at 2 m/s² to `top` m/s, held 20 s, down at 2 m/s², 5 s at 0.
    fn up_hold_down(top: f64) -> Vec<f64> {
        let ramp = top / 2.0;
        trace(30.0 + 2.0 * ramp, |t| {
            if t < 5.0 {
                0.0
            } else if t < 5.0 + ramp {
                2.0 * (t - 5.0)
            } else if t < 25.0 + ramp {
                top
            } else {
                (top - 2.0 * (t - 25.0 - ramp)).max(0.0)
            }
        })
    }

    #[test]
    fn smoothing_spreads_a_spike_by_the_twice_applied_5_point_average_and_creep_is_standstill() {
        // One sample of 25 m/s among 0 (well inside a trace): the 5-point average applied twice
        // is the triangle (1, 2, 3, 4, 5, 4, 3, 2, 1)/25 × 25 over 9 samples, so the smoothed
        // speeds sum to 25 and D = 25 × 0.1 = 2.5 m.
        let mut v = vec![0.0; 41];
        v[20] = 25.0;
        let w = moving_average_5(&moving_average_5(&v));
        assert_eq!(&w[16..25], &[1.0, 2.0, 3.0, 4.0, 5.0, 4.0, 3.0, 2.0, 1.0]);
        let q = drive_quality_10hz(&road(), &v, &v);
        assert!((q.distance_target_m - 2.5).abs() < 1e-12);
        // RMSSE against standing still is that of the smoothed triangle:
        // √((1 + 4 + 9 + 16 + 25 + 16 + 9 + 4 + 1)/41) m/s.
        let q = drive_quality_10hz(&road(), &[0.0; 41], &v);
        assert!(
            (q.rmsse_kmh - 3.6 * (85.0_f64 / 41.0).sqrt()).abs() < 1e-12,
            "{}",
            q.rmsse_kmh
        );
        // Creeping at 0.03 m/s counts as standstill: no distance at all.
        let creep = vec![0.03; 41];
        assert_eq!(drive_quality_10hz(&road(), &creep, &creep).distance_target_m, 0.0);
    }

    #[test]
    fn a_driven_trace_equal_to_the_target_rates_zero() {
        let v = up_hold_down(20.0);
        let q = drive_quality_10hz(&road(), &v, &v);
        for x in [q.er_pct, q.dr_pct, q.eer_pct, q.ascr_pct, q.iwr_pct, q.rmsse_kmh] {
            assert_eq!(x, 0.0);
        }
        assert_eq!(q.time_outside_band_s, 0.0);
        assert_eq!(q.band_violation_max_kmh, 0.0);
        assert!(q.cycle_energy_target_kj > 0.0 && q.inertial_work_target_kj > 0.0);
    }

    #[test]
    fn constant_speed_one_percent_fast_by_hand() {
        // 100 s at 20 m/s against 20.2 m/s: 1000 distance samples of v·0.1 s (the first is
        // not counted), so D = 2000 m and 2020 m, DR = +1 %; no acceleration, so IW = ASC = 0
        // and their ratings are 0; CE = F_RL(v)·D, so ER = F_RL(20.2)·2020/(F_RL(20)·2000) − 1;
        // RMSSE = 0.2 m/s = 0.72 km/h.
        let r = road();
        let t = trace(100.0, |_| 20.0);
        let d = trace(100.0, |_| 20.2);
        let q = drive_quality_10hz(&r, &t, &d);
        assert!((q.distance_target_m - 2000.0).abs() < 1e-9, "{}", q.distance_target_m);
        assert!((q.dr_pct - 1.0).abs() < 1e-9, "{}", q.dr_pct);
        assert_eq!((q.iwr_pct, q.ascr_pct), (0.0, 0.0));
        let er = 100.0 * ((170.0 + 0.42 * 20.2 * 20.2) * 2020.0 / ((170.0 + 0.42 * 400.0) * 2000.0) - 1.0);
        assert!((q.er_pct - er).abs() < 1e-9, "{} vs {er}", q.er_pct);
        let eer = 100.0 * (1.0 - 1.01 / (1.0 + er / 100.0));
        assert!((q.eer_pct - eer).abs() < 1e-9, "{} vs {eer}", q.eer_pct);
        assert!((q.rmsse_kmh - 0.72).abs() < 1e-9, "{}", q.rmsse_kmh);
        // 0.72 km/h off is inside the ±2 km/h band.
        assert_eq!(q.time_outside_band_s, 0.0);
    }

    #[test]
    fn a_trace_scaled_by_1_01_gives_dr_and_ascr_of_one_percent() {
        // Smoothing, differencing and the sums are linear in v: D and ASC scale by 1.01
        // exactly, IW (Σ m·a·v·Δt) by 1.01². The trace never drops to the 0.03 m/s truncation.
        let t: Vec<f64> = up_hold_down(20.0).iter().map(|v| v + 1.0).collect();
        let d: Vec<f64> = t.iter().map(|v| 1.01 * v).collect();
        let q = drive_quality_10hz(&road(), &t, &d);
        assert!((q.dr_pct - 1.0).abs() < 1e-9, "{}", q.dr_pct);
        assert!((q.ascr_pct - 1.0).abs() < 1e-9, "{}", q.ascr_pct);
        assert!((q.iwr_pct - 2.01).abs() < 1e-9, "{}", q.iwr_pct);
    }

    #[test]
    fn inertial_work_of_a_monotone_acceleration_is_the_kinetic_energy_in_m_eff() {
        // Σ m·(v_{i+1} − v_{i−1})/(2Δt)·v_i·Δt telescopes to ½m(v_{n−2}v_{n−1} − v₀v₁) for a
        // trace whose acceleration never changes sign: 0 → 20 m/s at 2 m/s², held, gives
        // ½·2000·20² = 400 kJ whatever the smoothing. A car reaching only 19.8 m/s does
        // (19.8/20)² − 1 = −1.99 % of it; ASC = total speed change 20 m/s.
        let up = |top: f64| trace(30.0, move |t| (2.0 * (t - 5.0)).clamp(0.0, top));
        let q = drive_quality_10hz(&road(), &up(20.0), &up(19.8));
        assert!(
            (q.inertial_work_target_kj - 400.0).abs() < 1e-9,
            "{}",
            q.inertial_work_target_kj
        );
        assert!((q.iwr_pct - (0.99 * 0.99 - 1.0) * 100.0).abs() < 1e-9, "{}", q.iwr_pct);
        assert!((q.absolute_speed_change_target_mps - 20.0).abs() < 1e-9);
        assert!((q.ascr_pct + 1.0).abs() < 1e-9, "{}", q.ascr_pct);
        // Up and back down: ASC counts both, 40 m/s; IW only the acceleration.
        let q = drive_quality_10hz(&road(), &up_hold_down(20.0), &up_hold_down(20.0));
        assert!((q.absolute_speed_change_target_mps - 40.0).abs() < 1e-9);
        assert!((q.inertial_work_target_kj - 400.0).abs() < 1e-9);
    }

    #[test]
    fn band_one_second_late_is_inside_one_and_a_half_is_outside() {
        // Target: 0 for 10 s, +2 m/s² (7.2 km/h per s) for 10 s, 20 m/s for 20 s.
        let target = |t: f64| (2.0 * (t - 10.0)).clamp(0.0, 20.0);
        let t = trace(40.0, target);
        // 1 s late: v(t) = target(t − 1), the band's lower edge + 2 km/h.
        let late1 = trace(40.0, |s| target(s - 1.0));
        let q = drive_quality_10hz(&road(), &t, &late1);
        assert_eq!(q.time_outside_band_s, 0.0);
        // 1.5 s late: 0.5 s × 7.2 km/h/s = 3.6 km/h below min over [t − 1, t + 1], 1.6 km/h
        // outside on the ramp. Outside while 2(t − 11)·3.6 > 2 at the start (t > 11.278) and
        // (20 − 2(t − 11.5))·3.6 > 2 at the end (t < 21.222): samples 11.3 … 21.2 s, 10.0 s.
        let late15 = trace(40.0, |s| target(s - 1.5));
        let q = drive_quality_10hz(&road(), &t, &late15);
        assert!((q.time_outside_band_s - 10.0).abs() < 1e-9, "{}", q.time_outside_band_s);
        assert!(
            (q.band_violation_max_kmh - 1.6).abs() < 1e-9,
            "{}",
            q.band_violation_max_kmh
        );
        // A steady 1.9 km/h too fast is inside. 2.1 km/h too fast is outside (by 0.1 km/h)
        // only where the trace within ±1 s rises no higher than now: t ≤ 9 s and t ≥ 20 s,
        // 91 + 201 samples = 29.2 s; on the ramp the band reaches target(t + 1) + 2 km/h.
        let fast = |dv: f64| trace(40.0, move |s| target(s) + dv / 3.6);
        assert_eq!(drive_quality_10hz(&road(), &t, &fast(1.9)).time_outside_band_s, 0.0);
        let q = drive_quality_10hz(&road(), &t, &fast(2.1));
        assert!((q.time_outside_band_s - 29.2).abs() < 1e-9, "{}", q.time_outside_band_s);
        assert!((q.band_violation_max_kmh - 0.1).abs() < 1e-9);
    }

    #[test]
    fn the_meter_resamples_a_10ms_feed_onto_the_10hz_grid() {
        let f = |t: f64| (2.0 * (t - 3.0)).clamp(0.0, 15.0);
        let g = |t: f64| (1.9 * (t - 3.2)).clamp(0.0, 15.0);
        let mut m = DriveQualityMeter::new(road());
        for k in 0..=3000 {
            let t = 7.0 + k as f64 * 0.01;
            m.push(t, f(t - 7.0), g(t - 7.0));
        }
        let direct = drive_quality_10hz(&road(), &trace(30.0, f), &trace(30.0, g));
        let fed = m.finish();
        assert_eq!(fed.samples, 301);
        assert!((fed.iwr_pct - direct.iwr_pct).abs() < 1e-9);
        assert!((fed.er_pct - direct.er_pct).abs() < 1e-9);
        assert!((fed.time_outside_band_s - direct.time_outside_band_s).abs() < 1e-9);
        // Ignored: time not advancing, NaN.
        m.push(10.0, 1.0, 1.0);
        m.push(40.0, f64::NAN, 1.0);
        assert_eq!(m.finish().samples, 301);
        // Times at any spacing, through the slice function.
        let times: Vec<f64> = (0..=600).map(|k| k as f64 * 0.05).collect();
        let q = drive_quality(
            &road(),
            &times,
            &times.iter().map(|&t| f(t)).collect::<Vec<_>>(),
            &times.iter().map(|&t| g(t)).collect::<Vec<_>>(),
        );
        assert!((q.iwr_pct - direct.iwr_pct).abs() < 1e-9);
    }

    #[test]
    fn empty_and_tiny_traces_give_zeros_not_nan() {
        for n in 0..4 {
            let v = vec![0.0; n];
            let q = drive_quality_10hz(&road(), &v, &v);
            let s = serde_json::to_string(&q).unwrap();
            assert!(!s.contains("null") && !s.contains("NaN"), "{s}");
            assert_eq!(q.samples, n);
        }
        let q = DriveQualityMeter::new(road()).finish();
        assert_eq!(q, DriveQuality::default());
        // Driven trace standing still against a moving target: finite, −100 %.
        let q = drive_quality_10hz(&road(), &up_hold_down(10.0), &vec![0.0; up_hold_down(10.0).len()]);
        for x in [q.dr_pct, q.iwr_pct, q.er_pct] {
            assert!((x + 100.0).abs() < 1e-9, "{x}");
        }
        assert_eq!(q.eer_pct, 0.0);
    }

    fn cycle(t: &[f64], v: &[f64]) -> Cycle {
        Cycle::new("hand", t.to_vec(), v.to_vec()).unwrap()
    }

    #[test]
    fn braking_demand_of_a_constant_deceleration_stop_by_hand() {
        // 20 m/s to 0 in 10 s (a = −2 m/s²), braking throughout since m_eff·2 = 4000 N exceeds
        // A + C·v² ≤ 338 N: E = ∫₀^{v₀} (m_eff·|a| − A − C·v²)·v dv/|a|
        //   = (m_eff·|a| − A)·v₀²/(2|a|) − C·v₀⁴/(4|a|) = 3830·100 − 0.42·160000/8 = 374 600 J.
        let r = road();
        let e = cycle_braking_demand_j(&r, &cycle(&[0.0, 10.0], &[20.0, 0.0]));
        assert!((e - 374_600.0).abs() < 1e-6, "{e}");
        // Held at 20 m/s first and after: no braking there on the flat.
        let e2 = cycle_braking_demand_j(&r, &cycle(&[0.0, 5.0, 15.0, 30.0], &[20.0, 20.0, 0.0, 0.0]));
        assert!((e2 - 374_600.0).abs() < 1e-6, "{e2}");
    }

    #[test]
    fn braking_demand_of_a_gentle_deceleration_starts_where_drag_no_longer_suffices() {
        // 30 m/s down at 0.2 m/s²: the car needs brakes only below v* where A + C·v*² =
        // m_eff·0.2, v* = √(230/0.42) = 23.4 m/s. With k = A − m_eff·0.2 = −230 N:
        // E = ∫₀^{v*} (−k·v − C·v³) dv/|a| = k²/(4·C·|a|) = 230²/(4·0.42·0.2) = 157 440.5 J.
        let r = road();
        let e = cycle_braking_demand_j(&r, &cycle(&[0.0, 150.0], &[30.0, 0.0]));
        let hand = 230.0_f64.powi(2) / (4.0 * 0.42 * 0.2);
        assert!((e - hand).abs() < 1e-6 * hand, "{e} vs {hand}");
        // Gentler still than the rolling resistance alone: no braking at all.
        let e = cycle_braking_demand_j(&r, &cycle(&[0.0, 1000.0], &[30.0, 0.0]));
        assert_eq!(e, 0.0);
    }

    #[test]
    fn braking_demand_matches_a_fine_midpoint_rule_on_wltc() {
        // Composite midpoint rule, 2000 steps per 1 s segment: on each segment the integrand is
        // a cubic with at most one kink; the rule's error is ≤ h²/24·Σ|P''|·duration plus a kink
        // term O(h²), both far below 1e-6 of the total here.
        let r = road();
        let c = Cycle::embedded("wltc3b").unwrap();
        let exact = cycle_braking_demand_j(&r, &c);
        let (t0, t1) = (c.time_s()[0], *c.time_s().last().unwrap());
        let n = ((t1 - t0) * 2000.0) as usize;
        let h = (t1 - t0) / n as f64;
        let mut sum = 0.0;
        for k in 0..n {
            let t = t0 + (k as f64 + 0.5) * h;
            let v = c.speed_at(t);
            let a = c.acceleration_at(t);
            sum += (-(r.mass_eff_kg * a + r.force_n(v)) * v).max(0.0) * h;
        }
        assert!((exact - sum).abs() < 1e-6 * exact, "{exact} vs {sum}");
        assert!(exact > 4.0e6 && exact < 5.0e6, "{exact}");
    }
}
