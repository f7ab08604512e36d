//! The NMPC prediction model (paper eq. 14–22 with the corrected signs of SPEC §3).
//!
//! State x = (v, ω₁, ω₂) in (m/s, rad/s, rad/s), input T_m ≤ 0 (N·m, motor shaft),
//! parameter T_total ≥ 0 (wheel N·m, held over the horizon). One step of length Δt:
//!
//! 1. slips s_i = (R·ω_i − v)/v_f with v_f = max(v, v_ε), v_ε = 0.5 m/s (SPEC §2);
//! 2. μ_i = μ(s_i) and μ'_i = dμ/ds (Pacejka, eq. 5);
//! 3. closed-form load transfer (SPEC §3) at those μ: v̇* from
//!    [`crate::plant::vehicle::Body::load_transfer_accel`] with F_res = ½ρC_dA_F·v² + f_r·m·g·cosθ,
//!    then F_zi from [`crate::plant::vehicle::Body::axle_loads`]`(v̇*)`; F⁰_i = μ_i·F_zi;
//! 4. torques: T_m,wheel = i_t·T_m/η_g (generating), T_f1 = β·(T_total − |T_m,wheel|) (eq. 11),
//!    T_f2 = T_f1·(1 − β)/β (eq. 9); τ₁ = T_m,wheel − T_f1, τ₂ = −T_f2;
//! 5. **linearly implicit Euler** in (v, ω₁, ω₂) ([`PredictionModel::step`], the default
//!    [`PredictionScheme::LinearlyImplicitEuler`]), the scheme of the unlocked branch of the
//!    plant ([`crate::plant::Plant::step`]): the tyre force is linearised in (v, ω_i) about the
//!    step's start (docs/nmpc.md §1.2 item 5),
//!    F_i ≈ F⁰_i + c_i·(R·Δω_i − k_i·Δv), with c_i = F_zi·pos(μ'_i)/v_f (N·s/m) and
//!    k_i = −v_f·∂s_i/∂v (–): 1 + s_i for v > v_ε (∂s/∂v = −(1 + s)/v), 1 for v ≤ v_ε
//!    (∂s/∂v = −1/v_ε), so that the linearisation is the Jacobian of μ(s(v, ω_i))·F_zi; and
//!    J₁·Δω₁ = Δt·(τ₁ − R·F₁), J₂·Δω₂ = Δt·(τ₂ − R·F₂), m·Δv = Δt·(F₁ + F₂ − F_res − m·g·sinθ)
//!    solved in closed form:
//!    d_i = J_i + Δt·R²·c_i, α_i = F⁰_i + c_i·Δt·R·(τ_i − R·F⁰_i)/d_i, β_i = −c_i·k_i·J_i/d_i,
//!    Δv = Δt·(α₁ + α₂ − F_res − m·g·sinθ)/(m − Δt·(β₁ + β₂)), F_i = α_i + β_i·Δv,
//!    Δω_i = Δt·(τ_i − R·F_i)/J_i.
//!
//! [`PredictionScheme::Sdirk2`] ([`PredictionModel::stage`]) instead takes M substeps of a
//! two-stage L-stable SDIRK of the continuous model f(x), each stage solved by two Newton
//! iterations with the matrix of item 5 re-evaluated at the iterate, and the wheel lock
//! ω ≥ 0 (docs/nmpc.md §1.2): accurate near and past the μ peak at low speed, where the
//! one-step scheme overshoots, at 4·M model evaluations per period.
//!
//! J₁ = 2·J_w + J_rotor·i_t², J₂ = 2·J_w (SPEC §3). pos(y) = ½·(y + √(y² + δ²)) with
//! δ = [`STIFFNESS_SMOOTHING`] is a smooth max(y, 0) (the plant uses the sharp max): on the
//! stable side of the μ peak the step is implicit in the tyre stiffness and therefore stable at
//! Δt = 10 ms down to standstill; past the peak it becomes explicit, as the physics is unstable
//! there (the wheel locks). Unlike the plant the one-step model has no wheel locking, no v ≥ 0
//! clamp and no actuator lags: the friction and motor torques act at once. Everything is smooth except
//! at v = v_ε (the slip floor: s has a kink there and k_i jumps from 1 + s_i to 1, as ∂s/∂v
//! does), at the load-transfer denominator clamp and axle-load floors
//! (never reached in practice) and, in ∂/∂ω, at the loss map's speed nodes.

use super::dual::Real;
use crate::config::Calibration;
use crate::plant::motor::Motor;
use crate::plant::tire::{Pacejka, SLIP_SPEED_FLOOR_MPS};
use crate::plant::vehicle::Body;
use crate::units::G;
use crate::vehicle_model::VehicleModel;
use serde::{Deserialize, Serialize};

/// δ of the smooth max pos(μ') = ½(μ' + √(μ'² + δ²)) in the implicit tyre stiffness, 1/slip.
/// Small against the small-slip stiffness B·C·D (19 on the dry set).
pub const STIFFNESS_SMOOTHING: f64 = 1.0;

/// γ = 1 − 1/√2 of the two-stage L-stable SDIRK (Alexander 1977, SIAM J. Numer. Anal. 14,
/// Table 1; Hairer & Wanner, *Solving ODEs II*, §IV.6): order 2, stiffly accurate.
pub const SDIRK2_GAMMA: f64 = 1.0 - std::f64::consts::FRAC_1_SQRT_2;

/// Newton iterations per SDIRK stage (a fixed count, so one stage is one smooth, exactly
/// differentiable map: the dual numbers carry the derivatives of the iterations themselves).
pub const NEWTON_ITERATIONS: usize = 2;

/// How the prediction model integrates one control period (docs/nmpc.md §1.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictionScheme {
    /// One linearly implicit Euler step per period (module docs, item 5; the plant's scheme).
    /// The default: cheap and real-time (docs/nmpc.md §6.4), but inaccurate near and past the
    /// μ peak at low speed, where it overshoots (1220 of the 1680 points of the accuracy grid
    /// beyond 0.01 in slip).
    #[default]
    LinearlyImplicitEuler,
    /// M substeps of the two-stage L-stable SDIRK ([`SDIRK2_GAMMA`]), each stage's implicit
    /// equation Y = b + γh·f(Y) solved by [`NEWTON_ITERATIONS`] Newton iterations from the
    /// stage's start, with the wheel lock ω ≥ 0 as a complementarity; M from the measured
    /// speed ([`Integration::substeps`]). Accurate to 0.01 in slip at every period of the
    /// accuracy grid wherever the demand is within adhesion (issue 11), at 4·M evaluations of
    /// the model per period.
    Sdirk2,
}

impl PredictionScheme {
    /// Snake-case name, as in settings files and reports.
    pub fn name(self) -> &'static str {
        match self {
            PredictionScheme::Sdirk2 => "sdirk2",
            PredictionScheme::LinearlyImplicitEuler => "linearly_implicit_euler",
        }
    }
}

/// The prediction model's integration of one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Integration {
    /// The scheme.
    pub scheme: PredictionScheme,
    /// v_sub, m/s: [`PredictionScheme::Sdirk2`] takes M = clamp(⌈v_sub/v₀⌉, 1, M_max)
    /// substeps per period at the measured speed v₀ (held over a solve, so the discrete
    /// problem is one smooth function of the decision).
    pub substep_speed_mps: f64,
    /// M_max, substeps per period.
    pub max_substeps: usize,
}

impl Default for Integration {
    fn default() -> Self {
        Self {
            scheme: PredictionScheme::LinearlyImplicitEuler,
            substep_speed_mps: 25.0,
            max_substeps: 10,
        }
    }
}

impl Integration {
    /// M = clamp(⌈v_sub/v₀⌉, 1, M_max) substeps at measured speed `v0_mps` (1 for the linearly
    /// implicit Euler scheme; M_max at or below standstill and for a non-finite speed).
    pub fn substeps(&self, v0_mps: f64) -> usize {
        if self.scheme == PredictionScheme::LinearlyImplicitEuler {
            return 1;
        }
        let m_max = self.max_substeps.max(1);
        if v0_mps.is_nan() || v0_mps <= 0.0 || v0_mps.is_infinite() {
            return m_max;
        }
        let m = (self.substep_speed_mps / v0_mps).ceil();
        if m >= m_max as f64 {
            m_max
        } else {
            (m as usize).max(1)
        }
    }
}

/// The motor's bench loss map as the OCP sees it: the same node values as the plant's
/// [`crate::plant::motor::LossMap`], interpolated by a **cubic Hermite in torque** (node slopes
/// from the three-point parabola through each node and its neighbours, one-sided at the ends)
/// and linearly in speed, clamped outside the table like the plant's map. It is C¹ in T_m,
/// so the optimiser does not stall on the bilinear table's kinks, and reproduces a loss that
/// is quadratic in T_m exactly (the default parametric map's k_c·T² term); it differs from
/// the plant's bilinear value by at most the bilinear error (1.25 W on the default map).
#[derive(Debug, Clone)]
pub struct SmoothLoss {
    torque: Vec<f64>,
    speed: Vec<f64>,
    /// Values `[torque][speed]`, W.
    value: Vec<f64>,
    /// ∂L/∂T at the nodes, W/(N·m).
    slope: Vec<f64>,
    /// Spacing of uniform axes (`None` if not uniform).
    torque_step: Option<f64>,
    speed_step: Option<f64>,
}

/// Index of the cell holding x (clamped, [`crate::table::segment`]) and whether x lies
/// outside the axis. `step` is the spacing of a uniform axis (direct index), `None` for a
/// general one (binary search).
#[inline(always)]
fn cell_of(axis: &[f64], step: Option<f64>, x: f64) -> (usize, bool) {
    let outside = x < axis[0] || x > axis[axis.len() - 1];
    (crate::table::segment(axis, step, x), outside)
}

impl SmoothLoss {
    /// From the plant's map (its values at its nodes).
    pub fn new(map: &crate::plant::motor::LossMap) -> Self {
        let torque = map.torque_axis().to_vec();
        let speed = map.speed_axis().to_vec();
        let (nt, nw) = (torque.len(), speed.len());
        let mut value = vec![0.0; nt * nw];
        for i in 0..nt {
            for j in 0..nw {
                value[i * nw + j] = map.loss(torque[i], speed[j]);
            }
        }
        let mut slope = vec![0.0; nt * nw];
        for j in 0..nw {
            let y = |i: usize| value[i * nw + j];
            for i in 0..nt {
                slope[i * nw + j] = if nt == 2 {
                    (y(1) - y(0)) / (torque[1] - torque[0])
                } else {
                    // Derivative at x_i of the parabola through three neighbouring nodes.
                    let k = i.clamp(1, nt - 2);
                    let (x0, x1, x2) = (torque[k - 1], torque[k], torque[k + 1]);
                    let (y0, y1, y2) = (y(k - 1), y(k), y(k + 1));
                    let x = torque[i];
                    y0 * (2.0 * x - x1 - x2) / ((x0 - x1) * (x0 - x2))
                        + y1 * (2.0 * x - x0 - x2) / ((x1 - x0) * (x1 - x2))
                        + y2 * (2.0 * x - x0 - x1) / ((x2 - x0) * (x2 - x1))
                };
            }
        }
        let torque_step = crate::table::uniform_step(&torque);
        let speed_step = crate::table::uniform_step(&speed);
        Self {
            torque,
            speed,
            value,
            slope,
            torque_step,
            speed_step,
        }
    }

    /// Hermite value, ∂/∂T and ∂²/∂T² along speed column `j` at torque cell `i`, offset `t`.
    #[inline(always)]
    fn column(&self, i: usize, j: usize, x: f64) -> (f64, f64, f64) {
        let nw = self.speed.len();
        let h = self.torque[i + 1] - self.torque[i];
        let t = (x - self.torque[i]) / h;
        let (y0, y1) = (self.value[i * nw + j], self.value[(i + 1) * nw + j]);
        let (m0, m1) = (self.slope[i * nw + j] * h, self.slope[(i + 1) * nw + j] * h);
        let (t2, t3) = (t * t, t * t * t);
        let v =
            (2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + t) * m0 + (-2.0 * t3 + 3.0 * t2) * y1 + (t3 - t2) * m1;
        let d = ((6.0 * t2 - 6.0 * t) * y0
            + (3.0 * t2 - 4.0 * t + 1.0) * m0
            + (-6.0 * t2 + 6.0 * t) * y1
            + (3.0 * t2 - 2.0 * t) * m1)
            / h;
        let dd =
            ((12.0 * t - 6.0) * y0 + (6.0 * t - 4.0) * m0 + (-12.0 * t + 6.0) * y1 + (6.0 * t - 2.0) * m1) / (h * h);
        (v, d, dd)
    }

    /// (Loss, ∂L/∂T, ∂L/∂|ω|, ∂²L/∂T²) at (T, |ω|); W and its derivatives.
    #[inline(always)]
    pub fn eval(&self, torque_nm: f64, speed_radps: f64) -> (f64, f64, f64, f64) {
        let w = speed_radps.abs();
        let (i, t_out) = cell_of(&self.torque, self.torque_step, torque_nm);
        let (j, w_out) = cell_of(&self.speed, self.speed_step, w);
        let tq = torque_nm.clamp(self.torque[0], self.torque[self.torque.len() - 1]);
        let wc = w.clamp(self.speed[0], self.speed[self.speed.len() - 1]);
        let fw = (wc - self.speed[j]) / (self.speed[j + 1] - self.speed[j]);
        let (a, da, dda) = self.column(i, j, tq);
        let (b, db, ddb) = self.column(i, j + 1, tq);
        let v = a + (b - a) * fw;
        let (dt, ddt) = if t_out {
            (0.0, 0.0)
        } else {
            (da + (db - da) * fw, dda + (ddb - dda) * fw)
        };
        let dw = if w_out {
            0.0
        } else {
            (b - a) / (self.speed[j + 1] - self.speed[j])
        };
        (v, dt, dw, ddt)
    }
}

/// Constants of the prediction model, copied once from the ECU's [`VehicleModel`] (the
/// controller's calibration, not the simulated car).
#[derive(Debug, Clone)]
pub struct PredictionModel {
    /// Body constants of the controller's vehicle model: mass, geometry, drag, rolling
    /// resistance, grade (eq. 1–4).
    pub body: Body,
    /// Magic-formula tyre the controller believes (eq. 5; [`crate::strategy::nmpc::Nmpc::set_tire`]
    /// replaces it).
    pub tire: Pacejka,
    /// The motor: its regenerative envelope bounds the torque box (eq. 26); the OCP's losses
    /// come from [`PredictionModel::loss`], not from this map.
    pub motor: Motor,
    /// ECU calibration: the low-speed regen fade of the torque box (SPEC §8).
    pub calibration: Calibration,
    /// Rolling radius R_t, m.
    pub tire_radius_m: f64,
    /// Total gear ratio i_t = ω_m/ω₁, dimensionless.
    pub gear_ratio: f64,
    /// Gear efficiency η_g in (0, 1], dimensionless.
    pub gear_efficiency: f64,
    /// β, front share of friction.
    pub front_share: f64,
    /// 2·J_w + J_rotor·i_t², kg·m².
    pub inertia_front: f64,
    /// 2·J_w, kg·m².
    pub inertia_rear: f64,
    /// δ of pos(μ') (default [`STIFFNESS_SMOOTHING`]; 0 gives the plant's sharp max).
    pub stiffness_smoothing: f64,
    /// The loss map as the OCP interpolates it.
    pub loss: SmoothLoss,
    /// How one control period is integrated ([`PredictionModel::stage`]).
    pub integration: Integration,
    /// cos θ, sin θ of the grade, and the derived constants (computed once).
    cos_grade: f64,
    sin_grade: f64,
    /// f_r·m·g·cosθ, N.
    rolling_n: f64,
    /// m·g·sinθ, N.
    grade_n: f64,
}

impl PredictionModel {
    /// The prediction model of the vehicle model `m` (the controller's calibration), with the
    /// tyre of the road it believes.
    pub fn new(m: &VehicleModel) -> Self {
        Self {
            body: m.body().clone(),
            tire: m.tire(),
            motor: m.motor().clone(),
            calibration: m.calibration().clone(),
            tire_radius_m: m.tire_radius_m(),
            gear_ratio: m.gear_ratio(),
            gear_efficiency: m.gear_efficiency(),
            front_share: m.brake().front_share,
            inertia_front: m.inertia_front(),
            inertia_rear: m.inertia_rear(),
            stiffness_smoothing: STIFFNESS_SMOOTHING,
            loss: SmoothLoss::new(&m.motor().map),
            integration: Integration::default(),
            cos_grade: m.body().grade_rad.cos(),
            sin_grade: m.body().grade_rad.sin(),
            rolling_n: m.body().rolling_force(1.0),
            grade_n: m.body().grade_force(),
        }
    }

    /// μ(s) and dμ/ds (eq. 5), generic (the dual version carries d²μ/ds² in its tangents).
    #[inline(always)]
    pub fn mu_and_slope<S: Real>(&self, s: S) -> (S, S) {
        let p = &self.tire;
        let x = s * p.b;
        let xa = x.atan();
        let phi = x - (x - xa) * p.e;
        let dphi_ds = ((x * x + 1.0).recip_s() * p.e + (1.0 - p.e)) * p.b;
        let (sn, cs) = (phi.atan() * p.c).sin_cos();
        let mu = sn * p.d;
        let slope = cs * (p.d * p.c) / (phi * phi + 1.0) * dphi_ds;
        (mu, slope)
    }

    /// Slip (R·ω − v)/max(v, v_ε), generic version of [`crate::plant::tire::slip`].
    #[inline(always)]
    pub fn slip<S: Real>(&self, omega: S, v: S) -> S {
        let vf = if v.val() > SLIP_SPEED_FLOOR_MPS {
            v
        } else {
            S::cst(SLIP_SPEED_FLOOR_MPS)
        };
        (omega * self.tire_radius_m - v) / vf
    }

    /// Closed-form acceleration under load transfer, generic version of
    /// [`Body::load_transfer_accel`] (same formula, same denominator clamp).
    #[inline(always)]
    pub fn load_transfer_accel<S: Real>(&self, mu1: S, mu2: S, resist_n: S) -> S {
        let b = &self.body;
        let c = self.cos_grade;
        let num = (mu1 * b.b_m + mu2 * b.a_m) * (G * c / b.wheelbase_m) - resist_n / b.mass_kg - G * self.sin_grade;
        let den = -(mu2 - mu1) * (b.cg_height_m / b.wheelbase_m * c) + 1.0;
        let den = if den.val() > 0.1 { den } else { S::cst(0.1) };
        num / den
    }

    /// Axle loads at acceleration `accel`, generic version of [`Body::axle_loads`].
    #[inline(always)]
    pub fn axle_loads<S: Real>(&self, accel: S) -> (S, S) {
        let b = &self.body;
        let w = b.mass_kg * G * self.cos_grade / b.wheelbase_m;
        let shift = accel * (b.cg_height_m / G);
        let f = (-shift + b.b_m) * w;
        let r = (shift + b.a_m) * w;
        (
            if f.val() > 0.0 { f } else { S::cst(0.0) },
            if r.val() > 0.0 { r } else { S::cst(0.0) },
        )
    }

    /// Motor torque at the wheels while generating, i_t·T_m/η_g, N·m (T_m ≤ 0).
    #[inline(always)]
    pub fn wheel_torque<S: Real>(&self, motor_torque_nm: S) -> S {
        motor_torque_nm * (self.gear_ratio / self.gear_efficiency)
    }

    /// Front friction of eq. 11, β·(T_total − |T_m,wheel|), N·m (T_m ≤ 0; not clamped).
    pub fn friction_front(&self, demand_nm: f64, motor_torque_nm: f64) -> f64 {
        self.front_share * (demand_nm + self.wheel_torque(motor_torque_nm.min(0.0)))
    }

    /// The tyre forces and their linearisation at `x` (module docs, items 1–3 and 5):
    /// F⁰_j = μ_j·F_zj (N), c_j = F_zj·pos(μ'_j)/v_f (N·s/m), k_j = −v_f·∂s_j/∂v (–), and
    /// F_res = ½ρC_dA_F·v² + f_r·m·g·cosθ·[v > 0] (N).
    #[inline(always)]
    fn tyre<S: Real>(&self, x: [S; 3]) -> Tyre<S> {
        let r = self.tire_radius_m;
        let (v, w1, w2) = (x[0], x[1], x[2]);
        let vf = if v.val() > SLIP_SPEED_FLOOR_MPS {
            v
        } else {
            S::cst(SLIP_SPEED_FLOOR_MPS)
        };
        let s1 = (w1 * r - v) / vf;
        let s2 = (w2 * r - v) / vf;
        let (mu1, d1) = self.mu_and_slope(s1);
        let (mu2, d2) = self.mu_and_slope(s2);
        let roll = if v.val() > 0.0 { self.rolling_n } else { 0.0 };
        let resist = v * v * self.body.aero_coeff + roll;
        let accel = self.load_transfer_accel(mu1, mu2, resist);
        let (fz1, fz2) = self.axle_loads(accel);
        // −v_f·∂s_j/∂v (SPEC §2 slip): s = R·ω/v − 1 above the floor, so ∂s/∂v = −(1 + s)/v;
        // below it v_f = v_ε is constant and ∂s/∂v = −1/v_ε. Dimensionless.
        let k = if v.val() > SLIP_SPEED_FLOOR_MPS {
            [s1 + 1.0, s2 + 1.0]
        } else {
            [S::cst(1.0), S::cst(1.0)]
        };
        Tyre {
            f0: [mu1 * fz1, mu2 * fz2],
            c: [
                fz1 * pos(d1, self.stiffness_smoothing) / vf,
                fz2 * pos(d2, self.stiffness_smoothing) / vf,
            ],
            k,
            resist,
        }
    }

    /// Wheel torques (τ₁, τ₂), N·m (module docs, item 4): τ₁ = T_m,wheel − T_f1,
    /// τ₂ = −T_f2 with T_f1 = β·(T_total + T_m,wheel), T_f2 = T_f1·(1 − β)/β.
    #[inline(always)]
    fn wheel_torques<S: Real>(&self, t: S, demand_nm: f64) -> [S; 2] {
        let beta = self.front_share;
        let tw = self.wheel_torque(t);
        [tw * (1.0 - beta) - beta * demand_nm, -(tw + demand_nm) * (1.0 - beta)]
    }

    /// Solves (I − g·A)·δ = r for δ = (δv, δω₁, δω₂), with A the Jacobian of the continuous
    /// model in which the tyre force is linearised as in item 5 (F_j ≈ F⁰_j + c_j·(R·δω_j −
    /// k_j·δv), F_z held): δω_j = (r_j + g·R·c_j·k_j·δv/J_j)/(1 + g·R²·c_j/J_j) and
    /// δv·(1 − (g/m)·Σ c_j·(R·q_j − k_j)) = r_v + (g/m)·Σ c_j·R·p_j, where δω_j = p_j + q_j·δv.
    /// A wheel in `locked` has no dynamics (δω_j = r_j); its tyre still couples into v.
    /// With g = Δt and r = Δt·f(x) this is item 5's linearly implicit Euler step.
    #[inline(always)]
    fn newton_solve<S: Real>(&self, ty: &Tyre<S>, g: f64, r: [S; 3], locked: [bool; 2]) -> [S; 3] {
        let rt = self.tire_radius_m;
        let inertia = [self.inertia_front, self.inertia_rear];
        let gm = g / self.body.mass_kg;
        let mut p = [S::cst(0.0); 2];
        let mut q = [S::cst(0.0); 2];
        let mut lhs = S::cst(1.0);
        let mut rhs = r[0];
        for j in 0..2 {
            if locked[j] {
                p[j] = r[j + 1];
            } else {
                let den = ty.c[j] * (g * rt * rt / inertia[j]) + 1.0;
                p[j] = r[j + 1] / den;
                q[j] = ty.c[j] * ty.k[j] * (g * rt / inertia[j]) / den;
            }
            rhs = rhs + ty.c[j] * p[j] * (gm * rt);
            lhs = lhs - ty.c[j] * (q[j] * rt - ty.k[j]) * gm;
        }
        let dv = rhs / lhs;
        [dv, p[0] + q[0] * dv, p[1] + q[1] * dv]
    }

    /// The continuous model's right-hand side f(x) = (v̇, ω̇₁, ω̇₂) (m/s², rad/s², rad/s²;
    /// eq. 1, 6, 7 with SPEC §3's signs) and its tyre linearisation.
    #[inline(always)]
    fn rhs<S: Real>(&self, x: [S; 3], tau: [S; 2]) -> ([S; 3], Tyre<S>) {
        let ty = self.tyre(x);
        let rt = self.tire_radius_m;
        let f = [
            (ty.f0[0] + ty.f0[1] - ty.resist - self.grade_n) / self.body.mass_kg,
            (tau[0] - ty.f0[0] * rt) / self.inertia_front,
            (tau[1] - ty.f0[1] * rt) / self.inertia_rear,
        ];
        (f, ty)
    }

    /// Y = b + g·f(Y) with ω_j ≥ 0, by [`NEWTON_ITERATIONS`] Newton iterations from `y`
    /// (the matrix of [`PredictionModel::newton_solve`] at each iterate). A wheel at ω_j = 0
    /// whose update b_j + g·f_j(Y) would turn it backwards is locked (ω_j = 0, no tangents:
    /// a friction brake holds a wheel, it cannot drive it backwards).
    #[inline(always)]
    fn implicit_stage<S: Real>(&self, b: [S; 3], mut y: [S; 3], g: f64, tau: [S; 2]) -> [S; 3] {
        for _ in 0..NEWTON_ITERATIONS {
            let (f, ty) = self.rhs(y, tau);
            let mut r = [b[0] + f[0] * g - y[0], b[1] + f[1] * g - y[1], b[2] + f[2] * g - y[2]];
            let mut locked = [false; 2];
            for j in 0..2 {
                if y[j + 1].val() <= 0.0 && (b[j + 1] + f[j + 1] * g).val() <= 0.0 {
                    locked[j] = true;
                    r[j + 1] = -y[j + 1];
                }
            }
            let d = self.newton_solve(&ty, g, r, locked);
            for i in 0..3 {
                y[i] = y[i] + d[i];
            }
            for yj in y.iter_mut().skip(1) {
                if yj.val() < 0.0 {
                    *yj = S::cst(0.0);
                }
            }
        }
        y
    }

    /// One control period of length `dt` from `x` under motor torque `t` and demand
    /// `demand_nm`, in `substeps` substeps of the model's [`Integration::scheme`] (docs/nmpc.md
    /// §1.2): the prediction's stage map x_{i+1} = Φ(x_i, u_i). `substeps` is
    /// [`Integration::substeps`] of the measured speed, held over a solve.
    #[inline(always)]
    pub fn stage<S: Real>(&self, x: [S; 3], t: S, demand_nm: f64, dt: f64, substeps: usize) -> [S; 3] {
        self.stage_torques(x, self.wheel_torques(t, demand_nm), dt, substeps)
    }

    /// [`PredictionModel::stage`] under given wheel torques τ = (τ₁, τ₂) other than the
    /// tyres' (N·m, negative braking), held over the period: the body part of the
    /// actuator-aware stage map ([`super::actuator_ocp`]), in which the friction torque is a
    /// state rather than the rest of the demand.
    #[inline(always)]
    pub fn stage_torques<S: Real>(&self, x: [S; 3], tau: [S; 2], dt: f64, substeps: usize) -> [S; 3] {
        match self.integration.scheme {
            PredictionScheme::LinearlyImplicitEuler => self.step_torques(x, tau, dt),
            PredictionScheme::Sdirk2 => {
                let m = substeps.max(1);
                let h = dt / m as f64;
                let g = SDIRK2_GAMMA * h;
                let w = (1.0 - SDIRK2_GAMMA) / SDIRK2_GAMMA;
                let mut x = x;
                for _ in 0..m {
                    // Stage 1: Y₁ = x + γh·f(Y₁).
                    let y1 = self.implicit_stage(x, x, g, tau);
                    // Stage 2: Y₂ = x + (1 − γ)h·f(Y₁) + γh·f(Y₂), with h·f(Y₁) = (Y₁ − x)/γ
                    // (the residual-consistent form); x⁺ = Y₂ (stiffly accurate).
                    let b2 = [
                        x[0] + (y1[0] - x[0]) * w,
                        x[1] + (y1[1] - x[1]) * w,
                        x[2] + (y1[2] - x[2]) * w,
                    ];
                    let mut y0 = b2;
                    for yj in y0.iter_mut().skip(1) {
                        if yj.val() < 0.0 {
                            *yj = S::cst(0.0);
                        }
                    }
                    x = self.implicit_stage(b2, y0, g, tau);
                }
                x
            }
        }
    }

    /// [`PredictionModel::stage`] with the substeps of the model's integration at the state's
    /// own speed (a one-off prediction; a solve holds the measured speed's count instead).
    pub fn predict(&self, x: [f64; 3], t: f64, demand_nm: f64, dt: f64) -> [f64; 3] {
        self.stage(x, t, demand_nm, dt, self.integration.substeps(x[0]))
    }

    /// One linearly implicit Euler step of length `dt` from `x` = (v, ω₁, ω₂) under motor
    /// torque `t` with demand `demand_nm` (module docs, items 1–5; no wheel lock): the
    /// [`PredictionScheme::LinearlyImplicitEuler`] stage and the plant's unlocked scheme.
    /// Written in the closed form of item 5 (algebraically the matrix solve of
    /// [`PredictionModel::stage`]'s Newton iterations with g = Δt, r = Δt·f(x); kept in this
    /// form, whose rounding the published closed-loop figures were measured with).
    #[inline(always)]
    pub fn step<S: Real>(&self, x: [S; 3], t: S, demand_nm: f64, dt: f64) -> [S; 3] {
        self.step_torques(x, self.wheel_torques(t, demand_nm), dt)
    }

    /// [`PredictionModel::step`] under given wheel torques τ = (τ₁, τ₂), N·m.
    #[inline(always)]
    pub fn step_torques<S: Real>(&self, x: [S; 3], tau: [S; 2], dt: f64) -> [S; 3] {
        let r = self.tire_radius_m;
        let ty = self.tyre(x);
        let [tau1, tau2] = tau;
        let [f01, f02] = ty.f0;
        let [c1, c2] = ty.c;
        let [k1, k2] = ty.k;
        let (j1, j2) = (self.inertia_front, self.inertia_rear);
        let dd1 = c1 * (dt * r * r) + j1;
        let dd2 = c2 * (dt * r * r) + j2;
        let a1 = f01 + c1 * (dt * r) * (tau1 - f01 * r) / dd1;
        let a2 = f02 + c2 * (dt * r) * (tau2 - f02 * r) / dd2;
        let b1 = -(c1 * k1 * j1) / dd1;
        let b2 = -(c2 * k2 * j2) / dd2;
        let m = self.body.mass_kg;
        let dv = (a1 + a2 - ty.resist - self.grade_n) * dt / (-(b1 + b2) * dt + m);
        let f1 = a1 + b1 * dv;
        let f2 = a2 + b2 * dv;
        let dw1 = (tau1 - f1 * r) * (dt / j1);
        let dw2 = (tau2 - f2 * r) * (dt / j2);
        [x[0] + dv, x[1] + dw1, x[2] + dw2]
    }

    /// Regenerated electrical power P_reg = −T_m·ω_m − Loss(T_m, ω_m) (eq. 25), W, with
    /// ω_m = i_t·ω₁; Loss is the [`SmoothLoss`] interpolant of the plant's loss map.
    #[inline(always)]
    pub fn regen_power<S: Real>(&self, t: S, omega_front: S) -> S {
        self.regen_power_and_curvature(t, omega_front).0
    }

    /// P_reg and ∂²P_reg/∂T_m² (= −∂²Loss/∂T², W/(N·m)²).
    #[inline(always)]
    pub fn regen_power_and_curvature<S: Real>(&self, t: S, omega_front: S) -> (S, f64) {
        let wm = omega_front * self.gear_ratio;
        let (l, dl_dt, dl_dw, ddl) = self.loss.eval(t.val(), wm.val());
        let dl_dw = if wm.val() < 0.0 { -dl_dw } else { dl_dw };
        (-(t * wm) - S::chain2(l, dl_dt, dl_dw, t, wm), -ddl)
    }

    /// Lower bound of the motor torque box (≤ 0), N·m, from the measured state:
    /// −min(fade(v)·T_env(ω_m), T_total·η_g/i_t), with the envelope T_env at ω_m = i_t·ω₁
    /// ([`Motor::max_regen_torque`], eq. 26) scaled by the low-speed fade
    /// ([`Calibration::regen_fade`], SPEC §8) and the demand (|T_m,wheel| ≤ T_total, SPEC
    /// §5.1). The fade limits what the motor may brake with, not the demand: the same bound as
    /// the ECU's hard limit and `series` (battery aside, which is the soft current limit here).
    pub fn torque_lower_bound(&self, v_mps: f64, omega_front: f64, demand_nm: f64) -> f64 {
        // The envelope only: the battery is the OCP's soft current limit.
        let env = self
            .motor
            .regen_torque_limit(self.gear_ratio * omega_front, f64::INFINITY, f64::INFINITY);
        let fade = self.calibration.regen_fade(v_mps);
        let demand = demand_nm.max(0.0) * self.gear_efficiency / self.gear_ratio;
        -(env * fade).min(demand)
    }
}

/// The tyre forces of both axles at one state and their linearisation (item 5).
#[derive(Clone, Copy)]
struct Tyre<S> {
    /// F⁰_j = μ_j·F_zj, N.
    f0: [S; 2],
    /// c_j = F_zj·pos(μ'_j)/v_f, N·s/m.
    c: [S; 2],
    /// k_j = −v_f·∂s_j/∂v, –.
    k: [S; 2],
    /// F_res, N.
    resist: S,
}

/// Smooth max(y, 0): ½·(y + √(y² + δ²)).
#[inline(always)]
fn pos<S: Real>(y: S, delta: f64) -> S {
    ((y * y + delta * delta).sqrt() + y) * 0.5
}

/// 1/x as a method (keeps the generic formulas readable).
trait Recip {
    fn recip_s(self) -> Self;
}
impl<S: Real> Recip for S {
    #[inline(always)]
    fn recip_s(self) -> Self {
        S::cst(1.0) / self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};
    use crate::optimizer::dual::D4;
    use crate::plant::{ActuatorCommand, Plant, PlantState};

    fn plant() -> Plant {
        Plant::new(&VehicleConfig::default(), Road::Dry).unwrap()
    }

    #[test]
    fn generic_helpers_equal_the_plant_functions() {
        let p = plant();
        let m = PredictionModel::new(&VehicleModel::of(&p));
        for s in [-0.9, -0.2, -0.05, 0.0, 0.03] {
            let (mu, d) = m.mu_and_slope(s);
            let (mu_p, d_p) = p.tire.mu_and_slope(s);
            assert!((mu - mu_p).abs() < 1e-14 && (d - d_p).abs() < 1e-12);
        }
        let a = m.load_transfer_accel(-0.7, -0.5, 120.0);
        assert!((a - p.body.load_transfer_accel(-0.7, -0.5, 120.0)).abs() < 1e-14);
        let (f, r) = m.axle_loads(-5.0);
        let (fp, rp) = p.body.axle_loads(-5.0);
        assert!((f - fp).abs() < 1e-9 && (r - rp).abs() < 1e-9);
        assert!((m.slip(30.0, 10.0) - crate::plant::tire::slip(30.0, p.tire_radius_m, 10.0)).abs() < 1e-15);
        // At a loss-map node the smooth loss equals the plant's table.
        let w = p.motor.map.speed_axis()[3];
        let rp = m.regen_power(-80.0, w / p.gear_ratio);
        assert!((rp + p.motor.electrical_power(-80.0, w)).abs() < 1e-9);
        // Between nodes it is the quadratic parametric loss itself (the Hermite reproduces
        // k_c·T²); the bilinear table is 1.25 W above it mid-cell (motor.rs test).
        let cfg = VehicleConfig::default();
        let (l, dl, _, ddl) = m.loss.eval(-95.0, w);
        let exact = crate::plant::motor::parametric_loss(&cfg.motor, -95.0, w);
        assert!((l - exact).abs() < 1e-9, "{l} vs {exact}");
        assert!((dl - 2.0 * 0.05 * -95.0).abs() < 1e-9 && (ddl - 0.1).abs() < 1e-9);
    }

    /// The smooth max pos(y) = ½·(y + √(y² + δ²)) by hand (3-4-5 triangles): pos(±3) at δ = 4
    /// is 4 and 1, pos(0) = δ/2, and δ = 0 gives the sharp max(y, 0).
    #[test]
    fn the_smooth_max_is_its_formula() {
        for (y, delta, want) in [
            (3.0, 4.0, 4.0),
            (-3.0, 4.0, 1.0),
            (0.0, 1.0, 0.5),
            (3.0, 0.0, 3.0),
            (-3.0, 0.0, 0.0),
        ] {
            assert_eq!(pos(y, delta), want, "pos({y}, {delta})");
        }
    }

    /// The name a report prints is the one a settings file takes (serde's snake case).
    #[test]
    fn a_schemes_name_is_its_settings_spelling() {
        for (scheme, name) in [
            (PredictionScheme::LinearlyImplicitEuler, "linearly_implicit_euler"),
            (PredictionScheme::Sdirk2, "sdirk2"),
        ] {
            assert_eq!(scheme.name(), name);
            assert_eq!(serde_json::to_string(&scheme).unwrap(), format!("\"{name}\""));
        }
    }

    /// The smooth loss by hand, on a table the default map does not reach: torque nodes 0, 1,
    /// 2, 4, 5 N·m (not uniform: the binary-search cell) with L = T³ W at ω = 0 and 2·T³ + 50
    /// W at ω = 100 rad/s. Node slopes are the derivatives of the parabola through each node and
    /// its neighbours (one-sided at the ends): −2, 4 (through 0, 1, 2: 3T² − 2T), 14 (through
    /// 1, 2, 4: 7T² − 14T + 8), 50, 72 (through 2, 4, 5: 11T² − 38T + 40), twice those at
    /// ω = 100. The cubic Hermite on [1, 2] at T = 1.5 (t = ½: h₀₀ = h₀₁ = ½, h₁₀ = −h₁₁ = ⅛,
    /// slopes times the cell width 1) gives, at ω = 0, ½·1 + ⅛·4 + ½·8 − ⅛·14 = 3.25 (the cubic
    /// itself is 3.375), ∂/∂T = −1.5·1 − ¼·4 + 1.5·8 − ¼·14 = 6 and ∂²/∂T² = −4 + 14 = 10; on
    /// [2, 4] at T = 3 (width 2) ½·8 + ⅛·28 + ½·64 − ⅛·100 = 27. Linear in speed between the
    /// columns (3.25 and 56.5 W at T = 1.5): ∂L/∂ω = 53.25/100 W·s/rad, and at ω = 50 (or −50:
    /// |ω|) L = 29.875 W, ∂/∂T = 9 and ∂²/∂T² = 15, the columns' means. Outside the table the
    /// value is the edge's and the derivative across it 0.
    #[test]
    fn the_smooth_loss_is_the_hermite_of_the_table_by_hand() {
        let torque = vec![0.0, 1.0, 2.0, 4.0, 5.0];
        let speed = vec![0.0, 100.0];
        let loss: Vec<f64> = torque
            .iter()
            .flat_map(|t: &f64| [t.powi(3), 2.0 * t.powi(3) + 50.0])
            .collect();
        let map = crate::plant::motor::LossMap::new(torque.clone(), speed, loss, "test").unwrap();
        let l = SmoothLoss::new(&map);
        let close = |a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)| {
            let d = [a.0 - b.0, a.1 - b.1, a.2 - b.2, a.3 - b.3];
            assert!(d.iter().all(|x| x.abs() < 1e-12), "{a:?} vs {b:?}");
        };
        // (L, ∂L/∂T, ∂L/∂|ω|, ∂²L/∂T²): at ω = 0 the speed slope is the cell's.
        close(l.eval(1.5, 0.0), (3.25, 6.0, 0.5325, 10.0));
        close(l.eval(1.5, 50.0), (29.875, 9.0, 0.5325, 15.0));
        close(l.eval(1.5, -50.0), (29.875, 9.0, 0.5325, 15.0));
        assert!((l.eval(3.0, 0.0).0 - 27.0).abs() < 1e-12);
        // At the nodes: the table's values and the parabolas' slopes.
        for (t, slope) in torque.iter().zip([-2.0, 4.0, 14.0, 50.0, 72.0]) {
            let (v, d, _, _) = l.eval(*t, 100.0);
            assert!(
                (v - (2.0 * t.powi(3) + 50.0)).abs() < 1e-12 && (d - 2.0 * slope).abs() < 1e-12,
                "T {t}: {v}, {d}"
            );
        }
        // Outside: clamped at the edge, flat across it (and the speed slope 0 beyond 100 rad/s).
        close(l.eval(6.0, 50.0), (212.5, 0.0, 1.75, 0.0));
        close(l.eval(-1.0, 50.0), (25.0, 0.0, 0.5, 0.0));
        close(l.eval(1.5, 150.0), (56.5, 12.0, 0.0, 20.0));
        // A two-node torque axis, 1 and 3 N·m: the chord's slope at both ends (a cubic Hermite
        // with equal end slopes (y₁ − y₀)/h is the straight line, here 1 + 2·(T − 1)).
        let map = crate::plant::motor::LossMap::new(vec![1.0, 3.0], vec![0.0, 100.0], vec![1.0, 1.0, 5.0, 5.0], "test");
        close(SmoothLoss::new(&map.unwrap()).eval(1.5, 10.0), (2.0, 2.0, 0.0, 0.0));
    }

    /// A one-off prediction is one period at the substeps of the state's own speed: the
    /// one-step scheme's step, and `sdirk2`'s M = 10 at 1 m/s (not one substep).
    #[test]
    fn predict_is_one_period_at_the_states_own_substeps() {
        let p = plant();
        let mut m = PredictionModel::new(&VehicleModel::of(&p));
        let x = [1.0, 0.97 / p.tire_radius_m, 0.99 / p.tire_radius_m];
        let (t, demand) = (-20.0, 300.0);
        assert_eq!(m.predict(x, t, demand, 0.01), m.step(x, t, demand, 0.01));
        m.integration.scheme = PredictionScheme::Sdirk2;
        assert_eq!(m.integration.substeps(1.0), 10);
        let ten = m.stage(x, t, demand, 0.01, 10);
        assert_eq!(m.predict(x, t, demand, 0.01), ten);
        assert_ne!(ten, m.stage(x, t, demand, 0.01, 1));
    }

    /// P_reg's dual-number derivatives in T_m and ω₁ are its central differences, the motor
    /// turning either way (the loss is even in ω_m, so its ω slope takes ω_m's sign), and its
    /// curvature in T_m is the second difference.
    #[test]
    fn the_regenerated_powers_derivatives_are_its_differences_both_ways_round() {
        let p = plant();
        let m = PredictionModel::new(&VehicleModel::of(&p));
        for (t, w) in [(-80.0, 40.3), (-80.0, -40.3), (-20.0, -71.7)] {
            let pd = m.regen_power(D4::var(t, 3), D4::var(w, 1));
            let f = |t: f64, w: f64| m.regen_power(t, w);
            let (ht, hw) = (1e-3, 1e-6);
            let dt = (f(t + ht, w) - f(t - ht, w)) / (2.0 * ht);
            let dw = (f(t, w + hw) - f(t, w - hw)) / (2.0 * hw);
            let ddt = (f(t + ht, w) - 2.0 * f(t, w) + f(t - ht, w)) / (ht * ht);
            assert!((pd.v - f(t, w)).abs() < 1e-12 * pd.v.abs());
            assert!(
                (pd.d[3] - dt).abs() < 1e-6 * dt.abs(),
                "∂/∂T at ({t}, {w}): {} vs {dt}",
                pd.d[3]
            );
            assert!(
                (pd.d[1] - dw).abs() < 1e-6 * dw.abs(),
                "∂/∂ω at ({t}, {w}): {} vs {dw}",
                pd.d[1]
            );
            let (_, curv) = m.regen_power_and_curvature(t, w);
            assert!(
                (curv - ddt).abs() < 1e-3 * ddt.abs(),
                "∂²/∂T² at ({t}, {w}): {curv} vs {ddt}"
            );
        }
    }

    #[test]
    fn the_box_fades_the_motor_envelope_not_the_demand() {
        // In the fade band (0.5 → 3 m/s) a demand below the faded envelope is the bound, as in
        // `series` and the ECU's hard limit; a larger one is cut to fade·T_env.
        let p = plant();
        let m = PredictionModel::new(&VehicleModel::of(&p));
        let (v, w) = (1.5, 1.5 / p.tire_radius_m);
        let fade = m.calibration.regen_fade(v);
        let env = m.motor.max_regen_torque(m.gear_ratio * w);
        assert!(
            (fade - 0.4).abs() < 1e-12 && env * fade > 40.0,
            "fade {fade}, envelope {env}"
        );
        let wheel = |motor_nm: f64| motor_nm * m.gear_ratio / m.gear_efficiency;
        assert!((m.torque_lower_bound(v, w, wheel(40.0)) + 40.0).abs() < 1e-9);
        assert!((m.torque_lower_bound(v, w, wheel(1000.0)) + env * fade).abs() < 1e-9);
        // Outside the band: the envelope or the demand; below 0.5 m/s: nothing.
        let w20 = 20.0 / p.tire_radius_m;
        let env20 = m.motor.max_regen_torque(m.gear_ratio * w20);
        assert!((m.torque_lower_bound(20.0, w20, wheel(40.0)) + 40.0).abs() < 1e-9);
        assert!((m.torque_lower_bound(20.0, w20, wheel(1000.0)) + env20).abs() < 1e-9);
        assert_eq!(m.torque_lower_bound(0.4, 0.4 / p.tire_radius_m, wheel(40.0)), 0.0);
    }

    #[test]
    fn one_step_equals_the_plant_step_with_instant_actuators() {
        // With the plant's actuators already at the commanded torques (no lag left), one plant
        // step of 10 ms equals one model step (same linearly implicit scheme, the same Δv factor
        // k_j = 1 + s_j: `plant::slip_speed_factor`), from free rolling and from a braking slip,
        // on the flat and on a 10 % grade up and down (whose force the flat road hides).
        for grade in [0.0, 10.0, -10.0] {
            let mut car = VehicleConfig::default();
            car.body.grade_pct = grade;
            let p = Plant::new(&car, Road::Dry).unwrap();
            let slips = [(1.0, 1.0), (0.99, 0.995), (0.93, 0.97)];
            assert_eq!(
                one_step_equals_the_plant_step_on(&p, 15.0, -60.0, 1500.0, &slips),
                (3, 0)
            );
        }
        // At low speed and at the slip's speed floor v_ε = 0.5 m/s itself (where the Δv factor
        // is 1): equal wherever the model's step leaves each wheel's slip velocity R·ω − v on the
        // side it started; where it crosses free rolling, the plant solves the step again with
        // the chord stiffness (its phase 3b) and ends behind the car, which the model does not
        // (at v_ε from −0.07 the model's front ends 0.052 m/s ahead, v 1.4 mm/s apart).
        let floor = crate::plant::tire::SLIP_SPEED_FLOOR_MPS;
        let slips = [(0.99, 0.995), (0.93, 0.97), (0.97, 0.99), (0.99, 0.97), (0.995, 0.999)];
        assert_eq!(
            one_step_equals_the_plant_step_on(&plant(), floor, -5.0, 60.0, &slips),
            (2, 3)
        );
        assert_eq!(
            one_step_equals_the_plant_step_on(&plant(), 2.0, -40.0, 600.0, &slips),
            (3, 2)
        );
    }

    /// One plant step and one model step (δ = 0, the plant's sharp max(μ', 0)) of 10 ms from
    /// each start (ω₁R/v, ω₂R/v) in `slips`, the actuators settled: equal to 1e-12 where the
    /// model's step keeps both slip velocities' signs; where it crosses free rolling on a wheel,
    /// the plant's (phase 3b) does not. Returns how many starts were (equal, crossing).
    fn one_step_equals_the_plant_step_on(
        p: &Plant,
        v: f64,
        t_m: f64,
        demand: f64,
        slips: &[(f64, f64)],
    ) -> (usize, usize) {
        let mut m = PredictionModel::new(&VehicleModel::of(p));
        m.stiffness_smoothing = 0.0; // the plant's sharp max(μ', 0)
        let t_f1 = m.friction_front(demand, t_m);
        let r = p.tire_radius_m;
        let mut counts = (0, 0);
        for &(k1, k2) in slips {
            let mut s = PlantState {
                motor_torque_nm: t_m,
                friction_front_nm: t_f1,
                omega_front: k1 * v / r,
                omega_rear: k2 * v / r,
                ..p.rolling_state(v, 0.5)
            };
            let x0 = [s.v_mps, s.omega_front, s.omega_rear];
            let cmd = ActuatorCommand {
                motor_torque_nm: t_m,
                friction_front_nm: t_f1,
                friction_rear_nm: None,
            };
            p.step(&mut s, &cmd, 0.01);
            assert!(!s.abs[0].active && !s.abs[1].active, "ω/ω₀ ({k1}, {k2}): no ABS here");
            let x1 = m.step(x0, t_m, demand, 0.01);
            let xp = [s.v_mps, s.omega_front, s.omega_rear];
            // Slip velocities at the start, after the model's step and after the plant's, m/s.
            let u0 = [r * x0[1] - x0[0], r * x0[2] - x0[0]];
            let um = [r * x1[1] - x1[0], r * x1[2] - x1[0]];
            let up = [r * xp[1] - xp[0], r * xp[2] - xp[0]];
            if (0..2).any(|j| u0[j] * um[j] < 0.0) {
                for j in 0..2 {
                    assert!(
                        u0[j] * up[j] > 0.0,
                        "ω/ω₀ ({k1}, {k2}): the plant's wheel {j} ends at {}",
                        up[j]
                    );
                }
                eprintln!(
                    "v {v} m/s, ω/ω₀ ({k1}, {k2}): R·ω − v from {u0:.4?} to {um:.4?} (model), {up:.4?} \
                     (plant) m/s; v apart by {:.2} mm/s",
                    1e3 * (x1[0] - xp[0]).abs()
                );
                counts.1 += 1;
                continue;
            }
            for (a, b) in x1.iter().zip(xp) {
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "ω/ω₀ ({k1}, {k2}): {a} vs {b}");
            }
            counts.0 += 1;
            // With the default δ the difference is O(δ²/μ'²): checked where μ' ≥ 17 (s ≥ −0.01),
            // at speed.
            if k1 < 0.98 || v < 1.0 {
                continue;
            }
            let x1d = PredictionModel::new(&VehicleModel::of(p)).step(x0, t_m, demand, 0.01);
            assert!(
                (x1d[0] - s.v_mps).abs() < 1e-5 && (x1d[1] - s.omega_front).abs() < 1e-3,
                "ω/ω₀ {k1}: δ = 1 gives {x1d:?}, plant ({}, {})",
                s.v_mps,
                s.omega_front
            );
        }
        counts
    }

    /// The tyre-force linearisation (F⁰_j, ∂F_j/∂ω_j, ∂F_j/∂v) a model step applies, recovered
    /// from two steps out of the same state under two motor torques: each step's force is
    /// F_j = (τ_j − J_j·Δω_j/Δt)/R (its wheel equation, exact), and F_j − F⁰_j = a_j·Δω_j +
    /// b_j·Δv holds for both, which is two equations for (a_j, b_j). Returns [(a_j, b_j)], N·s/rad
    /// and N·s/m. Exact at any Δt: the linearisation does not depend on the step size or torque.
    fn recovered_linearisation(m: &PredictionModel, x0: [f64; 3], demand: f64, dt: f64) -> [(f64, f64); 2] {
        let r = m.tire_radius_m;
        let s0 = [m.slip(x0[1], x0[0]), m.slip(x0[2], x0[0])];
        let (mu1, _) = m.mu_and_slope(s0[0]);
        let (mu2, _) = m.mu_and_slope(s0[1]);
        let resist = m.body.aero_force(x0[0]) + m.body.rolling_force(x0[0]);
        let (fz1, fz2) = m.axle_loads(m.load_transfer_accel(mu1, mu2, resist));
        let f0 = [mu1 * fz1, mu2 * fz2];
        let j = [m.inertia_front, m.inertia_rear];
        let mut rows = [[[0.0; 3]; 2]; 2]; // [wheel][torque case] = (Δω, Δv, F − F⁰)
        for (k, t_m) in [-20.0, -250.0].into_iter().enumerate() {
            let x1 = m.step(x0, t_m, demand, dt);
            let t_f1 = m.friction_front(demand, t_m);
            let tau = [
                m.wheel_torque(t_m) - t_f1,
                -t_f1 * (1.0 - m.front_share) / m.front_share,
            ];
            for w in 0..2 {
                let dw = x1[w + 1] - x0[w + 1];
                let f = (tau[w] - j[w] * dw / dt) / r;
                rows[w][k] = [dw, x1[0] - x0[0], f - f0[w]];
            }
        }
        let mut out = [(0.0, 0.0); 2];
        for w in 0..2 {
            let [[p, q, e], [pp, qq, ee]] = rows[w];
            let det = p * qq - q * pp;
            out[w] = ((e * qq - q * ee) / det, (p * ee - e * pp) / det);
        }
        out
    }

    #[test]
    fn the_step_linearises_the_exact_tyre_force_in_v_and_omega() {
        // docs/nmpc.md §1.2 step 5: F_j ≈ F⁰_j + c_j·(R·Δω_j − k_j·Δv), with k_j = 1 + s⁰_j above
        // the slip-speed floor (∂s/∂v = −(1 + s)/v) and 1 below it (∂s/∂v = −1/v_ε). Reference:
        // central differences of the exact force μ(s(v, ω_j))·F_zj at the step's axle loads.
        let p = plant();
        let mut m = PredictionModel::new(&VehicleModel::of(&p));
        m.stiffness_smoothing = 0.0; // c_j with the exact μ'
        let r = p.tire_radius_m;
        // (v, front slip, rear slip): braking at 10 m/s with s₁ = −0.08, and below the floor.
        for (v, s1, s2) in [(10.0, -0.08, -0.03), (25.0, -0.12, -0.05), (0.4, -0.1, -0.04)] {
            let vf = f64::max(v, SLIP_SPEED_FLOOR_MPS);
            let x0 = [v, (v + s1 * vf) / r, (v + s2 * vf) / r];
            let s0 = [m.slip(x0[1], v), m.slip(x0[2], v)];
            let (mu1, _) = m.mu_and_slope(s0[0]);
            let (mu2, _) = m.mu_and_slope(s0[1]);
            let resist = p.body.aero_force(v) + p.body.rolling_force(v);
            let fz = m.axle_loads(m.load_transfer_accel(mu1, mu2, resist));
            let fz = [fz.0, fz.1];
            let got = recovered_linearisation(&m, x0, 4000.0, 0.01);
            for w in 0..2 {
                let force = |vv: f64, ww: f64| m.mu_and_slope(m.slip(ww, vv)).0 * fz[w];
                let (hv, hw) = (1e-6 * v, 1e-6 * x0[w + 1]);
                let dfdv = (force(v + hv, x0[w + 1]) - force(v - hv, x0[w + 1])) / (2.0 * hv);
                let dfdw = (force(v, x0[w + 1] + hw) - force(v, x0[w + 1] - hw)) / (2.0 * hw);
                let (a, b) = got[w];
                assert!(
                    (a - dfdw).abs() <= 1e-5 * dfdw.abs(),
                    "v {v}, wheel {w}: ∂F/∂ω {a} vs {dfdw}"
                );
                assert!(
                    (b - dfdv).abs() <= 1e-5 * dfdv.abs(),
                    "v {v}, wheel {w}: ∂F/∂v {b} vs {dfdv} (slip {})",
                    s0[w]
                );
            }
        }
    }

    #[test]
    fn ten_steps_of_10_ms_track_a_fine_step_integration() {
        // SPEC §5.2 (prediction accuracy): over one horizon (N = 10, Δt = 10 ms) the model
        // tracks the continuous model, integrated with the same step at 10 µs (the scheme is
        // consistent whatever its linearisation, so the fine-step limit does not depend on it).
        // Without the (1 + s) factor of the Δv term the 10 ms prediction keeps σ = R·ω − v rather
        // than s, and the predicted front slip drifts by 2·10⁻⁴ (25 m/s) to 3·10⁻³ (1.5 m/s).
        let p = plant();
        let m = PredictionModel::new(&VehicleModel::of(&p));
        let r = p.tire_radius_m;
        for (v, t_m) in [(25.0, -100.0), (10.0, -80.0), (3.0, -30.0), (1.5, -10.0)] {
            let x0 = [v, v * 0.92 / r, v * 0.96 / r];
            let (mut coarse, mut fine) = (x0, x0);
            for _ in 0..10 {
                coarse = m.step(coarse, t_m, 4000.0, 0.01);
            }
            for _ in 0..10_000 {
                fine = m.step(fine, t_m, 4000.0, 1e-5);
            }
            let (sc, sf) = (m.slip(coarse[1], coarse[0]), m.slip(fine[1], fine[0]));
            assert!(
                (sc - sf).abs() < 1e-4,
                "v0 {v}: slip after 0.1 s {sc} vs fine-step {sf}"
            );
            assert!(
                (coarse[0] - fine[0]).abs() < 1e-4,
                "v0 {v}: v {} vs {}",
                coarse[0],
                fine[0]
            );
        }
    }

    #[test]
    fn step_is_stable_at_10_ms_down_to_standstill() {
        // Explicit Euler diverges below a few m/s at 10 ms; the linearly implicit step settles
        // the slip at its quasi-static value without oscillating sign.
        let p = plant();
        let m = PredictionModel::new(&VehicleModel::of(&p));
        let mut x = [3.0, 3.0 / p.tire_radius_m, 3.0 / p.tire_radius_m];
        let demand = 1200.0;
        let mut prev_s1 = 0.0;
        for k in 0..400 {
            x = m.step(x, -20.0, demand, 0.01);
            assert!(x.iter().all(|z| z.is_finite()));
            if x[0] < 0.05 {
                break;
            }
            let s1 = m.slip(x[1], x[0]);
            assert!(s1 <= 1e-9, "step {k}: slip {s1} > 0 while braking");
            if k > 5 && x[0] > 0.6 {
                assert!((s1 - prev_s1).abs() < 0.01, "step {k}: slip jumps {prev_s1} → {s1}");
            }
            prev_s1 = s1;
        }
        assert!(x[0] < 0.6, "the car brakes: v = {}", x[0]);
    }

    /// A car at rest on the flat with no torque stays at rest, exactly, with either scheme:
    /// at v = 0 the rolling resistance f_r·m·g·cosθ·[v > 0] is off (docs/nmpc.md §1.2, item 3), so
    /// nothing pushes the car backwards; the wheels free at zero slip carry no force. Just
    /// above standstill the resistance is on and the car slows.
    #[test]
    fn a_car_at_rest_stays_at_rest() {
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            let mut m = PredictionModel::new(&VehicleModel::of(&plant()));
            m.integration.scheme = scheme;
            let ms = m.integration.substeps(0.0);
            assert_eq!(m.stage([0.0; 3], 0.0, 0.0, 0.01, ms), [0.0; 3], "{scheme:?}");
            let v = 0.01;
            let x = [v, v / m.tire_radius_m, v / m.tire_radius_m];
            let next = m.stage(x, 0.0, 0.0, 0.01, m.integration.substeps(v));
            assert!(next[0] < v, "{scheme:?}: {next:?}");
        }
    }

    /// M = clamp(⌈v_sub/v₀⌉, 1, M_max) (docs/nmpc.md §1.2) by hand, its guards, and 1 for
    /// the one-step scheme whatever the speed.
    #[test]
    fn substeps_follow_the_documented_rule() {
        let sd = Integration {
            scheme: PredictionScheme::Sdirk2,
            ..Integration::default()
        };
        for (v, m) in [
            (40.0, 1),
            (25.0, 1),
            (24.9, 2),
            (12.5, 2),
            (10.0, 3),
            (5.0, 5),
            (2.6, 10),
            (2.5, 10),
            (0.3, 10),
        ] {
            assert_eq!(sd.substeps(v), m, "v₀ = {v}");
        }
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(sd.substeps(v), 10, "v₀ = {v}");
        }
        let one = Integration::default();
        assert_eq!(one.scheme, PredictionScheme::LinearlyImplicitEuler);
        for v in [0.3, 5.0, 40.0, f64::NAN] {
            assert_eq!(one.substeps(v), 1);
        }
    }

    /// `sdirk2` past adhesion, where its wheel lock acts (the accuracy grid's points within
    /// adhesion never lock a wheel), each case against the fine-step reference (2000 steps a
    /// period, the wheels clamped at ω ≥ 0), slips within 0.01:
    /// - a locked rear (ω₂ = 0), or both wheels locked, under a demand the road cannot carry,
    ///   and a free-rolling front spinning up beside a rear its brake holds: speed within
    ///   10⁻⁴ m/s, the rear at exactly 0 (the free front's speed errors are within
    ///   6·10⁻⁶ m/s; with the locked wheel's Newton row taking the other wheel's residual they
    ///   were 3·10⁻⁴ after one period and 1.2·10⁻³ after four);
    /// - a locked rear whose brake is released spins up with the reference;
    /// - rolling wheels braked into the lock on every road: ω never below 0 at a period's end.
    #[test]
    fn sdirk2_holds_a_locked_wheel_past_adhesion_with_the_reference() {
        let car = VehicleConfig::default();
        let r = car.wheels.tire_radius_m;
        for (road, v0, w1, z) in [
            (Road::Ice, 5.0, 5.0 * 0.95 / r, 0.8),
            (Road::Ice, 12.0, 0.0, 0.8),
            (Road::Wet, 3.0, 3.0 * 0.97 / r, 1.0),
            (Road::Snow, 8.0, 8.0 * 0.9 / r, 0.6),
        ] {
            let mut m = PredictionModel::new(&VehicleModel::new(&car, road).unwrap());
            m.integration.scheme = PredictionScheme::Sdirk2;
            let demand = z * car.body.mass_kg * G * r;
            let t_m = -40.0;
            let ms = m.integration.substeps(v0);
            let x0 = [v0, w1, 0.0];
            let (mut x, mut f) = (x0, x0);
            for k in 0..5 {
                x = m.stage(x, t_m, demand, 0.01, ms);
                f = crate::optimizer::accuracy::reference_stage(&m, f, t_m, demand, 0.01, 2000);
                let case = format!("{road} {v0} m/s ω₁ {w1:.1} z {z}, period {}", k + 1);
                assert_eq!(f[2], 0.0, "{case}: the reference's rear unlocks");
                assert_eq!(x[2], 0.0, "{case}: the rear unlocks: {x:?}");
                assert!((x[0] - f[0]).abs() < 1e-4, "{case}: v {} against {}", x[0], f[0]);
                let e1 = (m.slip(x[1], x[0]) - m.slip(f[1], f[0])).abs();
                assert!(e1 < 0.01, "{case}: front slip {x:?} against {f:?}");
            }
        }
        // The reference under given wheel torques: 2000 steps of the one-step scheme a period,
        // the wheels clamped at ω ≥ 0 (as `accuracy::reference_stage` under a demand).
        fn reference_torques(m: &PredictionModel, mut f: [f64; 3], tau: [f64; 2]) -> [f64; 3] {
            for _ in 0..2000 {
                f = m.step_torques(f, tau, 0.01 / 2000.0);
                f[1] = f[1].max(0.0);
                f[2] = f[2].max(0.0);
            }
            f
        }
        // A free-rolling front spinning up from −0.3 beside a rear held locked by its brake
        // (wheel torques given: the locked wheel's Newton row is its own, not the other's).
        let mut m = PredictionModel::new(&VehicleModel::new(&car, Road::Snow).unwrap());
        m.integration.scheme = PredictionScheme::Sdirk2;
        let tau = [0.0, -1500.0];
        let v0 = 6.0;
        let ms = m.integration.substeps(v0);
        let (mut x, mut f) = ([v0, v0 * 0.7 / r, 0.0], [v0, v0 * 0.7 / r, 0.0]);
        for k in 0..5 {
            x = m.stage_torques(x, tau, 0.01, ms);
            f = reference_torques(&m, f, tau);
            let case = format!("free front beside a locked rear, period {}", k + 1);
            assert_eq!(f[2], 0.0, "{case}: the reference's rear unlocks");
            assert_eq!(x[2], 0.0, "{case}: the rear unlocks: {x:?}");
            assert!((x[0] - f[0]).abs() < 1e-4, "{case}: v {} against {}", x[0], f[0]);
            let e1 = (m.slip(x[1], x[0]) - m.slip(f[1], f[0])).abs();
            assert!(e1 < 0.01, "{case}: front slip {x:?} against {f:?}");
        }
        // The brake released on a locked rear: the tyre spins it back up (the lock holds a
        // wheel only while the update would turn it backwards).
        let tau = [-300.0, -50.0];
        let (mut x, mut f) = ([v0, v0 * 0.97 / r, 0.0], [v0, v0 * 0.97 / r, 0.0]);
        for k in 0..5 {
            x = m.stage_torques(x, tau, 0.01, ms);
            f = reference_torques(&m, f, tau);
            let case = format!("a released rear, period {}", k + 1);
            assert!(f[2] > 0.0, "{case}: the reference's rear stays locked: {f:?}");
            for j in 1..3 {
                let e = (m.slip(x[j], x[0]) - m.slip(f[j], f[0])).abs();
                assert!(e < 0.01, "{case}: slips {x:?} against {f:?}");
            }
            assert!((x[0] - f[0]).abs() < 1e-4, "{case}: v {} against {}", x[0], f[0]);
        }
        assert!(m.slip(f[2], f[0]) > -0.5, "the reference's rear recovers: {f:?}");
        // Lock onsets: rolling wheels braked into the lock on every road, the wheels never
        // below ω = 0 at a period's end (a Newton iterate past zero is clamped: the lock is a
        // complementarity, not a soft bound), the slips with the reference's.
        for road in [Road::Ice, Road::Snow, Road::Wet, Road::Dry] {
            let mut m = PredictionModel::new(&VehicleModel::new(&car, road).unwrap());
            m.integration.scheme = PredictionScheme::Sdirk2;
            for v0 in [1.0, 2.0, 5.0] {
                for z in [0.5, 1.2] {
                    let demand = z * car.body.mass_kg * G * r;
                    let ms = m.integration.substeps(v0);
                    let x0 = [v0, v0 * 0.95 / r, v0 * 0.97 / r];
                    let (mut x, mut f) = (x0, x0);
                    let mut locked = false;
                    for k in 0..10 {
                        x = m.stage(x, -40.0, demand, 0.01, ms);
                        f = crate::optimizer::accuracy::reference_stage(&m, f, -40.0, demand, 0.01, 2000);
                        if f[0] < 0.05 || x[0] < 0.05 {
                            break;
                        }
                        let case = format!("{road} {v0} m/s z {z}, period {}", k + 1);
                        assert!(x[1] >= 0.0 && x[2] >= 0.0, "{case}: a wheel turns backwards: {x:?}");
                        locked |= f[1] == 0.0;
                        for j in 1..3 {
                            let e = (m.slip(x[j], x[0]) - m.slip(f[j], f[0])).abs();
                            assert!(e < 0.01, "{case}: slips {x:?} against {f:?}");
                        }
                    }
                    if z > 1.0 || road == Road::Ice || road == Road::Snow {
                        assert!(locked, "{road} {v0} m/s z {z}: the reference's front does not lock");
                    }
                }
            }
        }
    }

    /// `sdirk2` on a 10 % grade, up and down, against the fine-step reference of the same
    /// model (whose grade force the one-step scheme carries apart): five periods, speed within
    /// 10⁻⁴ m/s and slips within 0.01, and the grade visible (the speed after five periods
    /// differs from the flat road's by more than 10⁻² m/s).
    #[test]
    fn sdirk2_carries_the_grade_force_with_the_reference() {
        let flat = VehicleConfig::default();
        let r = flat.wheels.tire_radius_m;
        let demand = 0.3 * flat.body.mass_kg * G * r;
        let run = |car: &VehicleConfig| {
            let mut m = PredictionModel::new(&VehicleModel::new(car, Road::Wet).unwrap());
            m.integration.scheme = PredictionScheme::Sdirk2;
            let v0 = 10.0;
            let ms = m.integration.substeps(v0);
            let x0 = [v0, v0 * 0.96 / r, v0 * 0.98 / r];
            let (mut x, mut f) = (x0, x0);
            for k in 0..5 {
                x = m.stage(x, -60.0, demand, 0.01, ms);
                f = crate::optimizer::accuracy::reference_stage(&m, f, -60.0, demand, 0.01, 2000);
                let g = car.body.grade_pct;
                assert!(
                    (x[0] - f[0]).abs() < 1e-4,
                    "grade {g} %, period {}: v {} against {}",
                    k + 1,
                    x[0],
                    f[0]
                );
                for j in 1..3 {
                    let e = (m.slip(x[j], x[0]) - m.slip(f[j], f[0])).abs();
                    assert!(e < 0.01, "grade {g} %, period {}: slips {x:?} against {f:?}", k + 1);
                }
            }
            x[0]
        };
        let v_flat = run(&flat);
        for grade in [10.0, -10.0] {
            let mut car = flat.clone();
            car.body.grade_pct = grade;
            let v = run(&car);
            assert!(
                grade * (v_flat - v) > 1e-2 * grade.abs(),
                "grade {grade} %: v {v} against {v_flat} flat"
            );
        }
    }

    #[test]
    fn dual_step_gives_the_jacobian() {
        let p = plant();
        let m = PredictionModel::new(&VehicleModel::of(&p));
        let x = [12.0, 11.5 / p.tire_radius_m, 11.9 / p.tire_radius_m];
        let t = -70.0;
        let xd = [D4::var(x[0], 0), D4::var(x[1], 1), D4::var(x[2], 2)];
        let out = m.step(xd, D4::var(t, 3), 2000.0, 0.01);
        for k in 0..4 {
            let h = if k == 3 { 1e-4 } else { 1e-6 };
            let mut xp = x;
            let mut xm = x;
            let (mut tp, mut tm) = (t, t);
            if k < 3 {
                xp[k] += h;
                xm[k] -= h;
            } else {
                tp += h;
                tm -= h;
            }
            let fp = m.step(xp, tp, 2000.0, 0.01);
            let fm = m.step(xm, tm, 2000.0, 0.01);
            for r in 0..3 {
                let fd = (fp[r] - fm[r]) / (2.0 * h);
                assert!(
                    (out[r].d[k] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                    "d x{r}/d{k}: {} vs {fd}",
                    out[r].d[k]
                );
            }
        }
    }
}
