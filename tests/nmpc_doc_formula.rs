//! docs/nmpc.md §1.2–1.3 rebuilt from the page alone (vehicle constants from the config
//! defaults, nothing from `optimizer`), on a fixed instance where every term is active: the
//! slip and current penalties, the slip cost, the torque-variation term with a large first
//! step, and a non-zero output correction. The code's cost must match to 1e-10 relative.

// Indexed loops mirror the formulas being checked.
#![allow(clippy::needless_range_loop)]

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::{Integration, NmpcSettings, Ocp, OcpParams, PredictionModel, PredictionScheme, Workspace};
use brakeblend::plant::Plant;
use brakeblend::vehicle_model::VehicleModel;

const G: f64 = 9.81;

struct Car {
    m: f64,
    l: f64,
    a: f64,
    b: f64,
    h: f64,
    c_aero: f64,
    f_r: f64,
    r: f64,
    i_t: f64,
    eta: f64,
    beta: f64,
    j1: f64,
    j2: f64,
    pb: f64,
    pc: f64,
    pd: f64,
    pe: f64,
}

/// The tyre forces, their linearisation and the wheel torques at one state (§1.2).
struct Tyres {
    f0: [f64; 2],
    c: [f64; 2],
    k: [f64; 2],
    f_res: f64,
    tau: [f64; 2],
}

fn car(cfg: &VehicleConfig, road: Road) -> Car {
    let t = cfg.roads.get(road);
    let jw = cfg.wheels.wheel_inertia_kgm2;
    let it = cfg.driveline.gear_ratio;
    Car {
        m: cfg.body.mass_kg,
        l: cfg.body.wheelbase_m,
        a: cfg.body.cg_to_front_axle_m,
        b: cfg.body.wheelbase_m - cfg.body.cg_to_front_axle_m,
        h: cfg.body.cg_height_m,
        c_aero: 0.5 * cfg.body.air_density_kgpm3 * cfg.body.drag_coefficient * cfg.body.frontal_area_m2,
        f_r: cfg.body.rolling_resistance,
        r: cfg.wheels.tire_radius_m,
        i_t: it,
        eta: cfg.driveline.efficiency,
        beta: cfg.brakes.front_share,
        j1: 2.0 * jw + cfg.driveline.rotor_inertia_kgm2 * it * it,
        j2: 2.0 * jw,
        pb: t.b,
        pc: t.c,
        pd: t.d,
        pe: t.e,
    }
}

impl Car {
    /// Eq. 5 and its slope.
    fn mu(&self, s: f64) -> (f64, f64) {
        let x = self.pb * s;
        let phi = x - self.pe * (x - x.atan());
        let dphi = self.pb * (1.0 - self.pe + self.pe / (1.0 + x * x));
        let th = self.pc * phi.atan();
        (
            self.pd * th.sin(),
            self.pd * th.cos() * self.pc / (1.0 + phi * phi) * dphi,
        )
    }

    /// §1.2 items 1–4 and the linearisation of item 5 at x (level road): F⁰_j, c_j, k_j,
    /// F_res and the wheel torques τ_j.
    fn tyres(&self, x: [f64; 3], u: f64, demand: f64) -> Tyres {
        let (v, w1, w2) = (x[0], x[1], x[2]);
        let vf = v.max(0.5);
        let s1 = (self.r * w1 - v) / vf;
        let s2 = (self.r * w2 - v) / vf;
        let (mu1, d1) = self.mu(s1);
        let (mu2, d2) = self.mu(s2);
        let f_res = self.c_aero * v * v + if v > 0.0 { self.f_r * self.m * G } else { 0.0 };
        let den = (1.0 - self.h / self.l * (mu2 - mu1)).max(0.1);
        let acc = ((G / self.l) * (mu1 * self.b + mu2 * self.a) - f_res / self.m) / den;
        let fz1 = (self.m * G / self.l * (self.b - self.h * acc / G)).max(0.0);
        let fz2 = (self.m * G / self.l * (self.a + self.h * acc / G)).max(0.0);
        let pos = |y: f64| 0.5 * (y + (y * y + 1.0).sqrt());
        let tw = self.i_t * u / self.eta;
        let tf1 = self.beta * (demand + tw);
        Tyres {
            f0: [mu1 * fz1, mu2 * fz2],
            c: [fz1 * pos(d1) / vf, fz2 * pos(d2) / vf],
            // k_j = 1 + s_j above the slip-speed floor, 1 below it.
            k: if v > 0.5 { [1.0 + s1, 1.0 + s2] } else { [1.0, 1.0] },
            f_res,
            tau: [tw - tf1, -tf1 * (1.0 - self.beta) / self.beta],
        }
    }

    /// §1.2 `linearly_implicit_euler`, in the page's closed form.
    fn step(&self, x: [f64; 3], u: f64, demand: f64, dt: f64) -> [f64; 3] {
        let Tyres {
            f0,
            c,
            k: kv,
            f_res,
            tau,
        } = self.tyres(x, u, demand);
        let j = [self.j1, self.j2];
        let r = self.r;
        let mut al = [0.0; 2];
        let mut be = [0.0; 2];
        for k in 0..2 {
            let d = j[k] + dt * r * r * c[k];
            al[k] = f0[k] + c[k] * dt * r * (tau[k] - r * f0[k]) / d;
            be[k] = -c[k] * kv[k] * j[k] / d;
        }
        let dv = dt * (al[0] + al[1] - f_res) / (self.m - dt * (be[0] + be[1]));
        let f = [al[0] + be[0] * dv, al[1] + be[1] * dv];
        [
            x[0] + dv,
            x[1] + dt * (tau[0] - r * f[0]) / j[0],
            x[2] + dt * (tau[1] - r * f[1]) / j[1],
        ]
    }

    /// §1.2 item 5: f(x) and the linearisation (c_j, k_j) at x (level road).
    fn rhs(&self, x: [f64; 3], u: f64, demand: f64) -> ([f64; 3], [f64; 2], [f64; 2]) {
        let Tyres { f0, c, k, f_res, tau } = self.tyres(x, u, demand);
        let f = [
            (f0[0] + f0[1] - f_res) / self.m,
            (tau[0] - self.r * f0[0]) / self.j1,
            (tau[1] - self.r * f0[1]) / self.j2,
        ];
        (f, c, k)
    }

    /// §1.2 the matrix solve (I − g·A)·δ = r, with locked wheels.
    fn solve(&self, c: [f64; 2], k: [f64; 2], g: f64, r: [f64; 3], locked: [bool; 2]) -> [f64; 3] {
        let j = [self.j1, self.j2];
        let rt = self.r;
        let (mut p, mut q) = ([0.0; 2], [0.0; 2]);
        for i in 0..2 {
            if locked[i] {
                p[i] = r[i + 1];
            } else {
                let den = 1.0 + g * rt * rt * c[i] / j[i];
                p[i] = r[i + 1] / den;
                q[i] = g * rt * c[i] * k[i] / (j[i] * den);
            }
        }
        let num = r[0] + (g / self.m) * (c[0] * rt * p[0] + c[1] * rt * p[1]);
        let den = 1.0 - (g / self.m) * (c[0] * (rt * q[0] - k[0]) + c[1] * (rt * q[1] - k[1]));
        let dv = num / den;
        [dv, p[0] + q[0] * dv, p[1] + q[1] * dv]
    }

    /// §1.2 S(b, start): two Newton iterations on Y = b + g·f(Y) with ω ≥ 0.
    fn implicit(&self, b: [f64; 3], start: [f64; 3], g: f64, u: f64, demand: f64) -> [f64; 3] {
        let mut y = start;
        for _ in 0..2 {
            let (f, c, k) = self.rhs(y, u, demand);
            let mut r = [0.0; 3];
            let mut locked = [false; 2];
            for i in 0..3 {
                r[i] = b[i] + g * f[i] - y[i];
            }
            for i in 0..2 {
                if y[i + 1] <= 0.0 && b[i + 1] + g * f[i + 1] <= 0.0 {
                    locked[i] = true;
                    r[i + 1] = -y[i + 1];
                }
            }
            let d = self.solve(c, k, g, r, locked);
            for i in 0..3 {
                y[i] += d[i];
            }
            y[1] = y[1].max(0.0);
            y[2] = y[2].max(0.0);
        }
        y
    }

    /// §1.2 `sdirk2`: M = clamp(⌈25/v₀⌉, 1, 10) substeps of the two-stage SDIRK.
    fn sdirk2(&self, x: [f64; 3], u: f64, demand: f64, dt: f64, v0: f64) -> [f64; 3] {
        let m = ((25.0 / v0).ceil() as usize).clamp(1, 10);
        let gam = 1.0 - 1.0 / 2f64.sqrt();
        let h = dt / m as f64;
        let mut x = x;
        for _ in 0..m {
            let y1 = self.implicit(x, x, gam * h, u, demand);
            let mut b2 = [0.0; 3];
            for i in 0..3 {
                b2[i] = x[i] + (1.0 - gam) / gam * (y1[i] - x[i]);
            }
            let start = [b2[0], b2[1].max(0.0), b2[2].max(0.0)];
            x = self.implicit(b2, start, gam * h, u, demand);
        }
        x
    }

    /// One period of `scheme`.
    fn period(&self, scheme: PredictionScheme, x: [f64; 3], u: f64, demand: f64, dt: f64, v0: f64) -> [f64; 3] {
        match scheme {
            PredictionScheme::Sdirk2 => self.sdirk2(x, u, demand, dt, v0),
            PredictionScheme::LinearlyImplicitEuler => self.step(x, u, demand, dt),
        }
    }
}

/// §1.2 loss on the default parametric map: linear in speed between the table's speed nodes
/// of the quadratic-in-T model (the Hermite reproduces it exactly).
fn loss(cfg: &VehicleConfig, t: f64, w: f64) -> f64 {
    let m = &cfg.motor;
    let w = w.abs();
    let w_hi = m.max_speed_rpm * 2.0 * std::f64::consts::PI / 60.0;
    let nw = m.loss_map_speed_points;
    let dw = w_hi / (nw - 1) as f64;
    let j = ((w / dw) as usize).min(nw - 2);
    let (w0, w1) = (dw * j as f64, dw * (j + 1) as f64);
    let f = (w - w0) / (w1 - w0);
    let lp = |ww: f64| {
        m.loss_copper_w_per_nm2 * t * t
            + m.loss_iron_w_per_radps * ww
            + m.loss_windage_w_per_radps3 * ww * ww * ww
            + m.loss_constant_w
    };
    (1.0 - f) * lp(w0) + f * lp(w1)
}

#[test]
fn the_cost_on_the_doc_page_is_the_cost_in_the_code() {
    for scheme in [PredictionScheme::Sdirk2, PredictionScheme::LinearlyImplicitEuler] {
        cost_on_the_page(scheme);
    }
}

fn cost_on_the_page(scheme: PredictionScheme) {
    let cfg = VehicleConfig::default();
    let road = Road::Dry;
    let plant = Plant::new(&cfg, road).unwrap();
    let s = NmpcSettings::default();
    let n = 6;
    let mut model = PredictionModel::new(&VehicleModel::of(&plant));
    model.integration = Integration {
        scheme,
        ..Integration::default()
    };
    let ocp = Ocp {
        model,
        cost: s.cost_config(),
        horizon: n,
        dt_s: s.dt_s,
    };
    // 11 m/s, front slip −0.125 heading past s_lim = 0.1425, battery limited to 150 A.
    let v = 11.0;
    let p = OcpParams {
        x0: [v, v * 0.875 / 0.308, v * 0.96 / 0.308],
        prev_torque_nm: -60.0,
        demand_nm: 5400.0,
        ocv_v: 387.0,
        charge_limit_a: 150.0,
        slip_limit: 0.15 * (1.0 - s.slip_backoff),
        correction: [0.02, -1.0, 0.05],
        torque_min_nm: -300.0,
    };
    let u = [-150.0, -290.0, -280.0, -120.0, -200.0, -260.5];

    // The page's formula.
    let c = car(&cfg, road);
    let w = s.weights;
    let (eps, tau) = (s.smoothing_nm, s.penalty_smoothing);
    let sp = |g: f64| 0.5 * (g + (g * g + tau * tau).sqrt());
    let i_ref = p.charge_limit_a.max(10.0);
    let mut x = p.x0;
    let mut prev = p.prev_torque_nm;
    let (mut j_du, mut j_s, mut j_p, mut j_ps, mut j_pi) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..=n {
        let e = if i == 0 { [0.0; 3] } else { p.correction };
        let y = [x[0] + e[0], x[1] + e[1], x[2] + e[2]];
        let s1 = (c.r * y[1] - y[0]) / y[0].max(0.5);
        if i >= 1 {
            j_s += w.w_s * s1 * s1;
            j_ps += s.slip_penalty * sp((-p.slip_limit - s1) / p.slip_limit).powi(2);
        }
        if i < n {
            let wm = c.i_t * y[1];
            let preg = -u[i] * wm - loss(&cfg, u[i], wm);
            let ichg = preg / p.ocv_v;
            j_du += w.w_u * (((u[i] - prev).powi(2) + eps * eps).sqrt() - eps);
            j_p -= w.w_p * preg;
            j_pi += s.current_penalty * w.w_p * p.ocv_v * i_ref * sp((ichg - p.charge_limit_a) / i_ref).powi(2);
            prev = u[i];
            x = c.period(scheme, x, u[i], p.demand_nm, s.dt_s, p.x0[0]);
        }
    }
    let total = j_du + j_s + j_p + j_ps + j_pi;

    // The code's.
    let mut ws = Workspace::new(n);
    let t = ocp.terms(&p, &u, &mut ws);
    let j = ocp.cost(&p, &u, &mut ws);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-12);
    assert!(rel(j, total) < 1e-10, "J: code {j} vs page {total}");
    assert!(
        rel(t.torque_variation, j_du) < 1e-10,
        "{} vs {j_du}",
        t.torque_variation
    );
    assert!(rel(t.slip, j_s) < 1e-10, "{} vs {j_s}", t.slip);
    assert!(rel(t.regen_power, j_p) < 1e-10, "{} vs {j_p}", t.regen_power);
    assert!(rel(t.slip_penalty, j_ps) < 1e-10, "{} vs {j_ps}", t.slip_penalty);
    assert!(rel(t.current_penalty, j_pi) < 1e-10, "{} vs {j_pi}", t.current_penalty);
    // Every term matters on this instance.
    for (name, v) in [
        ("ΔT", j_du),
        ("slip", j_s),
        ("slip penalty", j_ps),
        ("current penalty", j_pi),
    ] {
        assert!(v > 1e-3, "{name} term {v} is not exercised");
    }
    assert!(j_p < -1.0);
    // And the states the page predicts are the code's.
    let mut xc = p.x0;
    for (i, ui) in u.iter().enumerate() {
        xc = c.period(scheme, xc, *ui, p.demand_nm, s.dt_s, p.x0[0]);
        for k in 0..3 {
            assert!(
                (ws.x[i + 1][k] - xc[k]).abs() <= 1e-10 * (1.0 + xc[k].abs()),
                "{scheme:?} x[{}][{k}]",
                i + 1
            );
        }
    }
}

/// A wheel that locks within the horizon (ice, 3 m/s, 0.6 g): the page's lock rule gives the
/// code's states, and the front wheel does stand still.
#[test]
fn a_locking_wheel_on_the_page_is_the_code_s() {
    let cfg = VehicleConfig::default();
    let road = Road::Ice;
    let vm = VehicleModel::new(&cfg, road).unwrap();
    let mut m = PredictionModel::new(&vm);
    m.integration.scheme = PredictionScheme::Sdirk2;
    let c = car(&cfg, road);
    let v = 3.0;
    let x0 = [v, v * 0.95 / c.r, v * 0.98 / c.r];
    let demand = 0.6 * c.m * G * c.r;
    let (mut xc, mut xp) = (x0, x0);
    let mut locked = false;
    for _ in 0..10 {
        xc = m.stage(xc, -20.0, demand, 0.01, m.integration.substeps(v));
        xp = c.sdirk2(xp, -20.0, demand, 0.01, v);
        for k in 0..3 {
            assert!((xc[k] - xp[k]).abs() <= 1e-10 * (1.0 + xp[k].abs()), "{xc:?} vs {xp:?}");
        }
        locked |= xc[1] == 0.0;
    }
    assert!(locked, "the front wheel did not lock: {xc:?}");
    // A wheel that locks within the first SDIRK stage of a substep (front slip −0.95): the
    // second stage then starts from b₂ with ω₁ < 0, clamped at 0 (§1.2).
    for s1 in [-0.95, -0.99] {
        let x0 = [v, v * (1.0 + s1) / c.r, v * 0.98 / c.r];
        let xc = m.stage(x0, -20.0, demand, 0.01, 1);
        let xp = c.sdirk2(x0, -20.0, demand, 0.01, 25.0);
        assert_eq!(xc[1], 0.0, "s1 = {s1}: {xc:?}");
        for k in 0..3 {
            assert!(
                (xc[k] - xp[k]).abs() <= 1e-12 * (1.0 + xp[k].abs()),
                "s1 = {s1}: {xc:?} vs {xp:?}"
            );
        }
    }
}
