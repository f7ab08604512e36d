//! Longitudinal vehicle body: road loads and load transfer (SPEC §3, paper eq. 1–4).
//!
//! m·v̇ = F_x1 + F_x2 − ½ρC_dA_F·v² − f_r·m·g·cosθ − m·g·sinθ, with axle loads
//! F_z1 = (m·g·cosθ/l)(b − h_g·v̇/g), F_z2 = (m·g·cosθ/l)(a + h_g·v̇/g).

use crate::config::VehicleConfig;
use crate::units::G;

/// Body constants derived once from the config (SI).
#[derive(Debug, Clone)]
pub struct Body {
    /// Vehicle mass m, kg.
    pub mass_kg: f64,
    /// Wheelbase l, m.
    pub wheelbase_m: f64,
    /// CG to front axle a, m.
    pub a_m: f64,
    /// CG to rear axle b = l − a, m.
    pub b_m: f64,
    /// CG height h_g, m.
    pub cg_height_m: f64,
    /// ½·ρ·C_d·A_F, N/(m/s)².
    pub aero_coeff: f64,
    /// Rolling resistance coefficient f_r, dimensionless.
    pub rolling_resistance: f64,
    /// Road grade angle θ, rad (positive uphill).
    pub grade_rad: f64,
}

impl Body {
    /// From the config: b = l − a, θ = atan(grade/100), ½·ρ·C_d·A_F.
    pub fn new(cfg: &VehicleConfig) -> Self {
        let b = &cfg.body;
        Self {
            mass_kg: b.mass_kg,
            wheelbase_m: b.wheelbase_m,
            a_m: b.cg_to_front_axle_m,
            b_m: b.cg_to_rear_axle_m(),
            cg_height_m: b.cg_height_m,
            aero_coeff: 0.5 * b.air_density_kgpm3 * b.drag_coefficient * b.frontal_area_m2,
            rolling_resistance: b.rolling_resistance,
            grade_rad: b.grade_rad(),
        }
    }

    /// Aerodynamic drag ½ρC_dA_F·v² (eq. 2), N, opposing forward motion.
    pub fn aero_force(&self, v: f64) -> f64 {
        self.aero_coeff * v * v
    }

    /// Rolling resistance f_r·m·g·cosθ, N, while the car moves (v > 0).
    pub fn rolling_force(&self, v: f64) -> f64 {
        if v > 0.0 {
            self.rolling_resistance * self.mass_kg * G * self.grade_rad.cos()
        } else {
            0.0
        }
    }

    /// Grade force m·g·sinθ, N (positive uphill, opposing forward motion).
    pub fn grade_force(&self) -> f64 {
        self.mass_kg * G * self.grade_rad.sin()
    }

    /// Static axle loads (v̇ = 0), N: (m·g·cosθ·b/l, m·g·cosθ·a/l).
    pub fn static_axle_loads(&self) -> (f64, f64) {
        self.axle_loads(0.0)
    }

    /// Axle loads at acceleration `accel` (eq. 3–4), N, each floored at 0 (a wheel lifts).
    pub fn axle_loads(&self, accel: f64) -> (f64, f64) {
        let w = self.mass_kg * G * self.grade_rad.cos() / self.wheelbase_m;
        let shift = self.cg_height_m * accel / G;
        ((w * (self.b_m - shift)).max(0.0), (w * (self.a_m + shift)).max(0.0))
    }

    /// Closed-form acceleration for given friction coefficients μ₁, μ₂ (SPEC §3):
    /// v̇ = [(g cosθ/l)(μ₁b + μ₂a) − F_res/m − g sinθ] / [1 − (h_g/l)(μ₂ − μ₁)cosθ],
    /// with F_res = aero + rolling, N. The denominator is kept ≥ 0.1 (it is 1 ± 0.2·Δμ for
    /// any real car).
    pub fn load_transfer_accel(&self, mu1: f64, mu2: f64, resist_n: f64) -> f64 {
        let c = self.grade_rad.cos();
        let num = G * c / self.wheelbase_m * (mu1 * self.b_m + mu2 * self.a_m)
            - resist_n / self.mass_kg
            - G * self.grade_rad.sin();
        let den = (1.0 - self.cg_height_m / self.wheelbase_m * (mu2 - mu1) * c).max(0.1);
        num / den
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 8 mutation testing: every grade term is 0 or 1 on the flat default road, so a
    /// 10 % grade is what tells cos θ from 1/cos θ and sin θ from 0.
    #[test]
    fn on_a_ten_percent_grade_every_road_load_and_axle_load_by_hand() {
        let mut cfg = VehicleConfig::default();
        cfg.body.grade_pct = 10.0;
        let body = Body::new(&cfg);
        let (m, g) = (1928.0, 9.81);
        let (cos, sin) = (1.0 / 1.01_f64.sqrt(), 0.1 / 1.01_f64.sqrt());
        let close = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{what}: {a} vs {b}");
        // f_r·m·g·cosθ = 0.009·1928·9.81·0.995037 = 169.38 N; m·g·sinθ = 1882.0 N.
        close(body.rolling_force(1.0), 0.009 * m * g * cos, "rolling");
        close(body.grade_force(), m * g * sin, "grade");
        // Axle loads under 0.5 g braking: m·g·cosθ/l·(b ∓ h·a/g).
        let (l, a, b, h) = (2.675, 1.263, 1.412, cfg.body.cg_height_m);
        let (f, r) = body.axle_loads(-0.5 * g);
        close(f, m * g * cos / l * (b + 0.5 * h), "front load");
        close(r, m * g * cos / l * (a - 0.5 * h), "rear load");
        // The closed-form v̇ satisfies its defining equation m·v̇ = μ₁F_z1(v̇) + μ₂F_z2(v̇) −
        // F_res − m·g·sinθ (SPEC §3), uphill and downhill.
        for grade in [10.0, -10.0] {
            cfg.body.grade_pct = grade;
            let body = Body::new(&cfg);
            let (mu1, mu2, resist) = (-0.8, -0.6, 300.0);
            let acc = body.load_transfer_accel(mu1, mu2, resist);
            let (fz1, fz2) = body.axle_loads(acc);
            let rhs = mu1 * fz1 + mu2 * fz2 - resist - body.grade_force();
            close(m * acc, rhs, "m·v̇ against the forces");
        }
    }

    #[test]
    fn static_axle_loads_by_hand() {
        // 1928 kg × 9.81 / 2.675 × b(1.412) = 9983.6 N front; × a(1.263) = 8930.0 N rear.
        let body = Body::new(&VehicleConfig::default());
        let (f, r) = body.static_axle_loads();
        assert!((f - 1928.0 * 9.81 * 1.412 / 2.675).abs() < 1e-9);
        assert!((f - 9983.6).abs() < 0.1 && (r - 8930.0).abs() < 0.1, "{f} {r}");
        assert!((f + r - 1928.0 * 9.81).abs() < 1e-9);
    }

    #[test]
    fn load_transfer_closes_the_loop() {
        // With the loads of the returned acceleration, μ·F_z gives that acceleration back.
        let body = Body::new(&VehicleConfig::default());
        let (mu1, mu2, res) = (-0.8, -0.6, 150.0);
        let a = body.load_transfer_accel(mu1, mu2, res);
        let (f1, f2) = body.axle_loads(a);
        let a_back = (mu1 * f1 + mu2 * f2 - res) / body.mass_kg;
        assert!((a - a_back).abs() < 1e-12, "{a} vs {a_back}");
        // Braking moves load forward: 0.8 g shifts m·g·h_g·0.8/l = 2998 N.
        let (f, _) = body.axle_loads(-0.8 * G);
        assert!((f - body.static_axle_loads().0 - 1928.0 * 9.81 * 0.53 * 0.8 / 2.675).abs() < 1e-6);
    }

    #[test]
    fn rolling_resistance_vanishes_at_standstill() {
        let body = Body::new(&VehicleConfig::default());
        assert_eq!(body.rolling_force(0.0), 0.0);
        assert!((body.rolling_force(1.0) - 0.009 * 1928.0 * 9.81).abs() < 1e-9);
        assert!((body.aero_force(10.0) - 0.5 * 1.206 * 0.29 * 2.4 * 100.0).abs() < 1e-9);
    }
}
