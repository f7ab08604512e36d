//! Pacejka magic-formula tyre (paper eq. 5) and the slip definition (SPEC §2).
//!
//! μ(s) = D·sin(C·atan(B·s − E·(B·s − atan(B·s)))), F_x = μ(s)·F_z, s negative in braking.

use crate::config::RoadConfig;

/// Speed floor v_ε of the slip denominator, m/s (SPEC §2: keeps slip finite at standstill).
pub const SLIP_SPEED_FLOOR_MPS: f64 = 0.5;

/// Longitudinal slip s = (ω·R − v) / max(v, v_ε) (eq. 6 rewritten, SPEC §2), dimensionless.
///
/// `omega` in rad/s, `radius` in m, `v` in m/s. Finite for every finite input.
pub fn slip(omega: f64, radius: f64, v: f64) -> f64 {
    (omega * radius - v) / v.max(SLIP_SPEED_FLOOR_MPS)
}

/// One magic-formula coefficient set (B, C, D, E), dimensionless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacejka {
    /// Stiffness factor B, dimensionless.
    pub b: f64,
    /// Shape factor C, dimensionless.
    pub c: f64,
    /// Peak factor D (the peak friction coefficient), dimensionless.
    pub d: f64,
    /// Curvature factor E, dimensionless.
    pub e: f64,
}

impl From<&RoadConfig> for Pacejka {
    fn from(r: &RoadConfig) -> Self {
        Self {
            b: r.b,
            c: r.c,
            d: r.d,
            e: r.e,
        }
    }
}

impl Pacejka {
    /// Friction coefficient μ(s) (eq. 5), odd in s.
    pub fn mu(&self, s: f64) -> f64 {
        let x = self.b * s;
        let phi = x - self.e * (x - x.atan());
        self.d * (self.c * phi.atan()).sin()
    }

    /// μ(s) and its slope dμ/ds, exact.
    pub fn mu_and_slope(&self, s: f64) -> (f64, f64) {
        let x = self.b * s;
        let phi = x - self.e * (x - x.atan());
        let dphi_ds = self.b * (1.0 - self.e + self.e / (1.0 + x * x));
        let arg = self.c * phi.atan();
        let mu = self.d * arg.sin();
        let slope = self.d * arg.cos() * self.c / (1.0 + phi * phi) * dphi_ds;
        (mu, slope)
    }

    /// Slip magnitude s* > 0 where |μ| peaks (golden-section search on (0, 1]), and that peak μ.
    pub fn peak(&self) -> (f64, f64) {
        // |μ| is unimodal on (0, 1] for the road sets we accept (C < 3, E ≤ 1).
        let (mut lo, mut hi) = (1e-6_f64, 1.0_f64);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..200 {
            let a = hi - g * (hi - lo);
            let b = lo + g * (hi - lo);
            if self.mu(a) > self.mu(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        let s = 0.5 * (lo + hi);
        (s, self.mu(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Roads;

    fn dry() -> Pacejka {
        Pacejka::from(&Roads::default().dry)
    }

    /// Hand calculation: μ peaks at D where C·atan(φ) = π/2, i.e. φ* = tan(π/(2C)); solve
    /// x − E(x − atan x) = φ* for x by bisection (independent of `peak`), s* = x/B.
    fn peak_by_hand(p: &Pacejka) -> f64 {
        let phi_star = (std::f64::consts::PI / (2.0 * p.c)).tan();
        let (mut lo, mut hi) = (0.0, 50.0);
        for _ in 0..200 {
            let x: f64 = 0.5 * (lo + hi);
            if x - p.e * (x - x.atan()) < phi_star {
                lo = x
            } else {
                hi = x
            }
        }
        0.5 * (lo + hi) / p.b
    }

    #[test]
    fn pacejka_peaks_match_hand_calculation_for_every_road() {
        // SPEC §8: dry peaks μ = 1.00 near 18 %, wet 0.82 near 9 %, snow 0.30 near 31 %, ice 0.10 near 39 %.
        let roads = Roads::default();
        let expected = [
            (&roads.dry, 1.00, 0.18),
            (&roads.wet, 0.82, 0.09),
            (&roads.snow, 0.30, 0.31),
            (&roads.ice, 0.10, 0.39),
        ];
        for (r, mu_peak, s_near) in expected {
            let p = Pacejka::from(r);
            let (s, mu) = p.peak();
            assert!((mu - mu_peak).abs() < 1e-9, "peak μ {mu} vs {mu_peak}");
            let s_hand = peak_by_hand(&p);
            assert!((s - s_hand).abs() < 1e-6, "peak slip {s} vs hand {s_hand}");
            assert!((s - s_near).abs() < 0.01, "peak slip {s} vs SPEC {s_near}");
            // braking side mirrors the driving side
            assert!((p.mu(-s) + mu).abs() < 1e-12);
        }
        // Dry: x* = 1.8019 from 0.03x + 0.97 atan x = tan(π/3.8) = 1.0863 → s* = 0.1802.
        assert!((dry().peak().0 - 0.1802).abs() < 1e-4);
    }

    #[test]
    fn slope_matches_central_difference() {
        let p = dry();
        for s in [-0.9, -0.3, -0.18, -0.05, -1e-3, 0.0, 0.02, 0.4] {
            let h = 1e-6;
            let fd = (p.mu(s + h) - p.mu(s - h)) / (2.0 * h);
            let (_, slope) = p.mu_and_slope(s);
            assert!((slope - fd).abs() < 1e-6 * (1.0 + fd.abs()), "s={s}: {slope} vs {fd}");
        }
        // Small-slip stiffness dμ/ds(0) = B·C·D.
        assert!((p.mu_and_slope(0.0).1 - 10.0 * 1.9 * 1.0).abs() < 1e-12);
    }

    #[test]
    fn slip_is_finite_and_defined_at_standstill() {
        assert_eq!(slip(0.0, 0.3, 0.0), 0.0);
        assert!((slip(0.0, 0.3, 10.0) + 1.0).abs() < 1e-15); // locked wheel
        assert!((slip(10.0 / 0.3, 0.3, 10.0)).abs() < 1e-12); // free rolling
        assert!((slip(0.0, 0.3, 0.25) + 0.5).abs() < 1e-12); // below v_ε the floor applies
    }
}
