//! Unit conversions used at the edges (CLI, files, reports). SI everywhere inside (SPEC §2).

/// Standard gravity, m/s².
pub const G: f64 = 9.81;

/// km/h → m/s.
pub fn kmh_to_mps(kmh: f64) -> f64 {
    kmh / 3.6
}
/// m/s → km/h.
pub fn mps_to_kmh(mps: f64) -> f64 {
    mps * 3.6
}
/// mph → m/s (international mile, 1609.344 m).
pub fn mph_to_mps(mph: f64) -> f64 {
    mph * 1609.344 / 3600.0
}
/// rad/s → rpm.
pub fn radps_to_rpm(w: f64) -> f64 {
    w * 60.0 / (2.0 * std::f64::consts::PI)
}
/// rpm → rad/s.
pub fn rpm_to_radps(rpm: f64) -> f64 {
    rpm * 2.0 * std::f64::consts::PI / 60.0
}
/// J → kJ.
pub fn j_to_kj(j: f64) -> f64 {
    j / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_trip() {
        assert!((kmh_to_mps(36.0) - 10.0).abs() < 1e-12);
        assert!((mps_to_kmh(kmh_to_mps(123.4)) - 123.4).abs() < 1e-12);
        assert!((mph_to_mps(60.0) - 26.8224).abs() < 1e-9);
        assert!((rpm_to_radps(radps_to_rpm(314.0)) - 314.0).abs() < 1e-9);
    }
}
