//! Fault injection (issue 5): a schedule of actuator, battery, sensor and controller faults
//! read from a TOML file (`--fault FILE`) or given by a named scenario.
//!
//! ```toml
//! [[fault]]
//! kind = "motor_unavailable"   # from at_s the motor gives no torque
//! at_s = 1.5
//!
//! [[fault]]
//! kind = "wheel_speed_noise"   # Gaussian noise on one wheel-speed sensor, seeded
//! at_s = 2.0
//! axle = "front"
//! std_radps = 3.0
//! seed = 7
//! ```
//!
//! Kinds and their fields: `motor_unavailable`; `motor_capped` (`cap_nm`, the largest torque
//! magnitude the motor still gives); `charge_refused` (the battery's charge limit I_max → 0);
//! `wheel_speed_stuck` (`axle`: the sensor keeps its last value); `wheel_speed_bias` (`axle`,
//! `factor`: the sensor reads factor × the true speed); `wheel_speed_noise` (`axle`,
//! `std_radps`, `seed`); `speed_estimate_factor` (`factor`: the vehicle-speed estimate reads
//! factor × v); `nmpc_budget_exhausted` (every NMPC solve runs out of budget);
//! `sensor_nan` (`signal` = `vehicle_speed`, `wheel_front` or `wheel_rear` reads NaN).
//!
//! Sensor faults act on what the blending strategy and the brake ECU's supervisor
//! (`crate::supervisor`) measure. The ABS keeps its own wheel-speed channel and the driver
//! model looks out of the window: neither sees a sensor fault (a simplification).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A wheel-speed sensor's axle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axle {
    /// The front-axle wheel-speed sensor (ω₁).
    Front,
    /// The rear-axle wheel-speed sensor (ω₂).
    Rear,
}

/// A measured signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Signal {
    /// The vehicle-speed estimate v, m/s.
    VehicleSpeed,
    /// The front wheel speed ω₁, rad/s.
    WheelFront,
    /// The rear wheel speed ω₂, rad/s.
    WheelRear,
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FaultKind {
    /// The motor gives no torque at all, driving or generating.
    MotorUnavailable,
    /// The motor's torque magnitude is capped.
    MotorCapped {
        /// Largest motor-shaft torque magnitude |T_m| the motor still gives, N·m, ≥ 0.
        cap_nm: f64,
    },
    /// The battery accepts no charge: charge-current limit I_max = 0.
    ChargeRefused,
    /// A wheel-speed sensor keeps the value it read at the fault's onset.
    WheelSpeedStuck {
        /// The sensor's axle.
        axle: Axle,
    },
    /// A wheel-speed sensor reads a multiple of the true speed.
    WheelSpeedBias {
        /// The sensor's axle.
        axle: Axle,
        /// Reading ÷ true wheel speed, dimensionless, ≥ 0.
        factor: f64,
    },
    /// Gaussian noise on a wheel-speed sensor (the reading is floored at 0).
    WheelSpeedNoise {
        /// The sensor's axle.
        axle: Axle,
        /// Standard deviation of the noise, rad/s, ≥ 0.
        std_radps: f64,
        /// Seed of the noise generator [`Noise`] (1 when the file gives none).
        seed: u64,
    },
    /// The vehicle-speed estimate reads a multiple of the true speed v.
    SpeedEstimateFactor {
        /// Estimate ÷ true speed, dimensionless, ≥ 0.
        factor: f64,
    },
    /// Every NMPC solve runs out of its budget, so the NMPC falls back (no effect on the
    /// other strategies).
    NmpcBudgetExhausted,
    /// A measured signal reads NaN.
    SensorNan {
        /// The signal that reads NaN.
        signal: Signal,
    },
}

impl FaultKind {
    /// Snake-case name, as in the file.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::MotorUnavailable => "motor_unavailable",
            FaultKind::MotorCapped { .. } => "motor_capped",
            FaultKind::ChargeRefused => "charge_refused",
            FaultKind::WheelSpeedStuck { .. } => "wheel_speed_stuck",
            FaultKind::WheelSpeedBias { .. } => "wheel_speed_bias",
            FaultKind::WheelSpeedNoise { .. } => "wheel_speed_noise",
            FaultKind::SpeedEstimateFactor { .. } => "speed_estimate_factor",
            FaultKind::NmpcBudgetExhausted => "nmpc_budget_exhausted",
            FaultKind::SensorNan { .. } => "sensor_nan",
        }
    }
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fault {
    /// Onset time, s (run time: cycle time, or time since the start of a stop run).
    pub at_s: f64,
    /// What goes wrong from `at_s` on (it stays for the rest of the run).
    #[serde(flatten)]
    pub kind: FaultKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum KindName {
    MotorUnavailable,
    MotorCapped,
    ChargeRefused,
    WheelSpeedStuck,
    WheelSpeedBias,
    WheelSpeedNoise,
    SpeedEstimateFactor,
    NmpcBudgetExhausted,
    SensorNan,
}

/// One `[[fault]]` table as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultEntry {
    kind: KindName,
    at_s: f64,
    cap_nm: Option<f64>,
    axle: Option<Axle>,
    factor: Option<f64>,
    std_radps: Option<f64>,
    seed: Option<u64>,
    signal: Option<Signal>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultFile {
    #[serde(default)]
    fault: Vec<FaultEntry>,
}

impl FaultEntry {
    fn into_fault(self, file: &str, i: usize) -> Result<Fault> {
        let key = |f: &str| format!("fault[{i}].{f}");
        let need = |v: Option<f64>, f: &str, ok: fn(f64) -> bool, what: &str| -> Result<f64> {
            let v = v.ok_or_else(|| Error::invalid(file, &key(f), "missing for this kind"))?;
            if !v.is_finite() || !ok(v) {
                return Err(Error::invalid(file, &key(f), format!("{v}: must be {what}")));
            }
            Ok(v)
        };
        let axle =
            |a: Option<Axle>| a.ok_or_else(|| Error::invalid(file, &key("axle"), "missing: \"front\" or \"rear\""));
        if !(self.at_s.is_finite() && self.at_s >= 0.0) {
            return Err(Error::invalid(
                file,
                &key("at_s"),
                format!("{}: must be a finite time >= 0", self.at_s),
            ));
        }
        // Fields that the kind does not use are errors, so nothing the user wrote is ignored.
        let used: &[&str] = match self.kind {
            KindName::MotorCapped => &["cap_nm"],
            KindName::WheelSpeedStuck => &["axle"],
            KindName::WheelSpeedBias => &["axle", "factor"],
            KindName::WheelSpeedNoise => &["axle", "std_radps", "seed"],
            KindName::SpeedEstimateFactor => &["factor"],
            KindName::SensorNan => &["signal"],
            _ => &[],
        };
        let present = [
            ("cap_nm", self.cap_nm.is_some()),
            ("axle", self.axle.is_some()),
            ("factor", self.factor.is_some()),
            ("std_radps", self.std_radps.is_some()),
            ("seed", self.seed.is_some()),
            ("signal", self.signal.is_some()),
        ];
        if let Some((f, _)) = present.iter().find(|(f, p)| *p && !used.contains(f)) {
            return Err(Error::invalid(file, &key(f), "not used by this fault kind"));
        }
        let kind = match self.kind {
            KindName::MotorUnavailable => FaultKind::MotorUnavailable,
            KindName::MotorCapped => FaultKind::MotorCapped {
                cap_nm: need(self.cap_nm, "cap_nm", |v| v >= 0.0, ">= 0")?,
            },
            KindName::ChargeRefused => FaultKind::ChargeRefused,
            KindName::WheelSpeedStuck => FaultKind::WheelSpeedStuck { axle: axle(self.axle)? },
            KindName::WheelSpeedBias => FaultKind::WheelSpeedBias {
                axle: axle(self.axle)?,
                factor: need(self.factor, "factor", |v| v >= 0.0, ">= 0")?,
            },
            KindName::WheelSpeedNoise => FaultKind::WheelSpeedNoise {
                axle: axle(self.axle)?,
                std_radps: need(self.std_radps, "std_radps", |v| v >= 0.0, ">= 0")?,
                seed: self.seed.unwrap_or(1),
            },
            KindName::SpeedEstimateFactor => FaultKind::SpeedEstimateFactor {
                factor: need(self.factor, "factor", |v| v >= 0.0, ">= 0")?,
            },
            KindName::NmpcBudgetExhausted => FaultKind::NmpcBudgetExhausted,
            KindName::SensorNan => FaultKind::SensorNan {
                signal: self.signal.ok_or_else(|| {
                    Error::invalid(
                        file,
                        &key("signal"),
                        "missing: vehicle_speed, wheel_front or wheel_rear",
                    )
                })?,
            },
        };
        Ok(Fault { at_s: self.at_s, kind })
    }
}

/// Parses a fault schedule (TOML text named `file` in errors).
pub fn parse(text: &str, file: &str) -> Result<Vec<Fault>> {
    let f: FaultFile = toml::from_str(text).map_err(|e| Error::Parse {
        file: file.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    if f.fault.is_empty() {
        return Err(Error::invalid(file, "fault", "no [[fault]] entries"));
    }
    f.fault
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            // A bad value is named with its line (`faults.toml:4`), as an editor shows it.
            e.into_fault(file, i)
                .map_err(|err| crate::config::with_line(err, |key| entry_line(text, i, key)))
        })
        .collect()
}

/// The 1-based line of the field of `key` (`fault[i].field`) inside the `index`-th (0-based)
/// `[[fault]]` table of `text`, if the file gives it there; else the table's header line.
fn entry_line(text: &str, index: usize, key: &str) -> Option<usize> {
    let field = key.rsplit_once('.').map(|(_, f)| f)?;
    let mut seen = None;
    let mut header = None;
    for (n, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with("[[") && l.trim_start_matches("[[").trim_end_matches("]]").trim() == "fault" {
            seen = Some(seen.map_or(0, |k| k + 1));
            if seen == Some(index) {
                header = Some(n + 1);
            }
            continue;
        }
        if l.starts_with('[') {
            if seen == Some(index) {
                break;
            }
            continue;
        }
        if seen == Some(index) {
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == field {
                    return Some(n + 1);
                }
            }
        }
    }
    header
}

/// Reads a fault schedule file.
pub fn from_file(path: &Path) -> Result<Vec<Fault>> {
    let text = crate::input::read_text(path)?;
    parse(&text, &path.display().to_string())
}

/// Deterministic Gaussian noise: xorshift64* with Box–Muller (no dependency, same numbers on
/// every machine for a seed).
#[derive(Debug, Clone)]
pub struct Noise {
    state: u64,
}

impl Noise {
    /// A generator seeded with `seed` (any value, 0 included).
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
        }
    }

    fn uniform(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        let x = self.state.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal sample.
    pub fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// The sensor layer: true signals in, measured signals out, with the active sensor faults.
#[derive(Debug, Clone)]
pub struct Sensors {
    faults: Vec<(Fault, Option<Noise>, Option<f64>)>,
}

/// What the brake ECU measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Vehicle-speed estimate v, m/s.
    pub v_mps: f64,
    /// Front wheel speed ω₁, rad/s.
    pub omega_front: f64,
    /// Rear wheel speed ω₂, rad/s.
    pub omega_rear: f64,
}

impl Measured {
    fn wheel_mut(&mut self, axle: Axle) -> &mut f64 {
        match axle {
            Axle::Front => &mut self.omega_front,
            Axle::Rear => &mut self.omega_rear,
        }
    }
}

impl Sensors {
    /// The sensor layer for the schedule `faults` (non-sensor faults in it are ignored here).
    pub fn new(faults: &[Fault]) -> Self {
        Self {
            faults: faults
                .iter()
                .map(|f| {
                    let noise = match f.kind {
                        FaultKind::WheelSpeedNoise { seed, .. } => Some(Noise::new(seed)),
                        _ => None,
                    };
                    (*f, noise, None)
                })
                .collect(),
        }
    }

    /// Measurements at time `t` of the true (v, ω₁, ω₂).
    pub fn measure(&mut self, t: f64, v: f64, omega_front: f64, omega_rear: f64) -> Measured {
        let mut m = Measured {
            v_mps: v,
            omega_front,
            omega_rear,
        };
        for (f, noise, stuck) in &mut self.faults {
            if t < f.at_s {
                continue;
            }
            match f.kind {
                FaultKind::WheelSpeedStuck { axle } => {
                    let w = m.wheel_mut(axle);
                    *w = *stuck.get_or_insert(*w);
                }
                FaultKind::WheelSpeedBias { axle, factor } => *m.wheel_mut(axle) *= factor,
                FaultKind::WheelSpeedNoise { axle, std_radps, .. } => {
                    let n = noise.as_mut().map_or(0.0, |n| n.gaussian()) * std_radps;
                    let w = m.wheel_mut(axle);
                    *w = (*w + n).max(0.0);
                }
                FaultKind::SpeedEstimateFactor { factor } => m.v_mps *= factor,
                FaultKind::SensorNan { signal } => match signal {
                    Signal::VehicleSpeed => m.v_mps = f64::NAN,
                    Signal::WheelFront => m.omega_front = f64::NAN,
                    Signal::WheelRear => m.omega_rear = f64::NAN,
                },
                _ => {}
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator against an independent implementation: xorshift64* (Vigna, ACM TOMS
    /// 2016: the 12/25/27 shifts and the 0x2545F4914F6CDD1D multiplier) with Box–Muller,
    /// written out again in Python from those definitions; its first three samples for seed
    /// 0 (whose scrambled state is 0 before the `| 1`) and seed 7 (whose is odd). Seed 0 is a
    /// stream, not a constant: mean and variance of 20 000 samples within 4σ of 0 and 1.
    /// The reference values come from (Python 3, `M = 2**64 - 1`):
    ///
    /// ```text
    /// s = (seed * 0x9E3779B97F4A7C15 & M) | 1
    /// def u():
    ///     global s
    ///     s ^= s >> 12; s ^= (s << 25) & M; s ^= s >> 27
    ///     return (((s * 0x2545F4914F6CDD1D & M) >> 11) + 0.5) / 2**53
    /// def g():
    ///     u1, u2 = u(), u()
    ///     return math.sqrt(-2 * math.log(u1)) * math.cos(2 * math.pi * u2)
    /// ```
    #[test]
    fn noise_is_xorshift64_star_with_box_muller_for_any_seed() {
        let cases = [
            (0, [-0.7577863290384502, -0.2641954195379086, 0.49144103642205755]),
            (7, [-1.1193414664238044, 0.9440506457890084, -0.16830562947362532]),
        ];
        for (seed, want) in cases {
            let mut n = Noise::new(seed);
            for w in want {
                let g = n.gaussian();
                assert!((g - w).abs() < 1e-12, "seed {seed}: {g} vs {w}");
            }
        }
        let mut n = Noise::new(0);
        let xs: Vec<f64> = (0..20_000).map(|_| n.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!(mean.abs() < 4.0 / (xs.len() as f64).sqrt(), "{mean}");
        assert!((var - 1.0).abs() < 4.0 * (2.0 / xs.len() as f64).sqrt(), "{var}");
    }

    #[test]
    fn a_bad_value_is_named_with_its_line_in_its_own_entry() {
        // The second entry's cap_nm (line 8), not the first entry's (line 4).
        let text = "[[fault]]\nkind = \"motor_capped\"\nat_s = 1.0\ncap_nm = 40.0\n\
                    [[fault]]\nkind = \"motor_capped\"\nat_s = 2.0\ncap_nm = -5.0\n";
        let e = parse(text, "f.toml").unwrap_err().to_string();
        assert!(e.contains("f.toml:8") && e.contains("`fault[1].cap_nm`"), "{e}");
        // A missing field names its entry's header line.
        let text = "[[fault]]\nkind = \"charge_refused\"\nat_s = 1.0\n[[fault]]\nkind = \"motor_capped\"\nat_s = 1.0\n";
        let e = parse(text, "f.toml").unwrap_err().to_string();
        assert!(e.contains("f.toml:4") && e.contains("`fault[1].cap_nm`"), "{e}");
    }

    #[test]
    fn parses_every_kind_and_names_bad_fields() {
        let text = r#"
[[fault]]
kind = "motor_unavailable"
at_s = 1.0
[[fault]]
kind = "motor_capped"
at_s = 1.0
cap_nm = 40.0
[[fault]]
kind = "wheel_speed_noise"
at_s = 2.0
axle = "front"
std_radps = 3.0
seed = 7
[[fault]]
kind = "sensor_nan"
at_s = 3.0
signal = "vehicle_speed"
"#;
        let f = parse(text, "f.toml").unwrap();
        assert_eq!(f.len(), 4);
        assert_eq!(f[1].kind, FaultKind::MotorCapped { cap_nm: 40.0 });
        let e = parse("[[fault]]\nkind = \"motor_capped\"\nat_s = 1.0\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("f.toml") && e.contains("fault[0].cap_nm"), "{e}");
        let e = parse("[[fault]]\nkind = \"melt\"\nat_s = 1.0\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("f.toml") && e.contains("melt"), "{e}");
        let e = parse("[[fault]]\nkind = \"charge_refused\"\nat_s = -1.0\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fault[0].at_s"), "{e}");
        let e = parse(
            "[[fault]]\nkind = \"charge_refused\"\nat_s = 1.0\nfactor = 2.0\n",
            "f.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("fault[0].factor") && e.contains("not used"), "{e}");
        assert!(parse("", "f.toml").unwrap_err().to_string().contains("no [[fault]]"));
    }

    #[test]
    fn sensors_stick_bias_add_seeded_noise_and_nan() {
        let faults = [
            Fault {
                at_s: 1.0,
                kind: FaultKind::WheelSpeedStuck { axle: Axle::Rear },
            },
            Fault {
                at_s: 0.0,
                kind: FaultKind::WheelSpeedBias {
                    axle: Axle::Front,
                    factor: 1.5,
                },
            },
        ];
        let mut s = Sensors::new(&faults);
        assert_eq!(
            s.measure(0.5, 10.0, 30.0, 31.0),
            Measured {
                v_mps: 10.0,
                omega_front: 45.0,
                omega_rear: 31.0
            }
        );
        assert_eq!(s.measure(1.0, 10.0, 30.0, 29.0).omega_rear, 29.0);
        assert_eq!(s.measure(2.0, 5.0, 15.0, 12.0).omega_rear, 29.0);
        let noisy = [Fault {
            at_s: 0.0,
            kind: FaultKind::WheelSpeedNoise {
                axle: Axle::Front,
                std_radps: 2.0,
                seed: 3,
            },
        }];
        let (mut a, mut b) = (Sensors::new(&noisy), Sensors::new(&noisy));
        let xs: Vec<f64> = (0..2000)
            .map(|_| a.measure(0.0, 10.0, 30.0, 30.0).omega_front - 30.0)
            .collect();
        let ys: Vec<f64> = (0..2000)
            .map(|_| b.measure(0.0, 10.0, 30.0, 30.0).omega_front - 30.0)
            .collect();
        assert_eq!(xs, ys, "same seed, same noise");
        let mean = xs.iter().sum::<f64>() / 2000.0;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 2000.0).sqrt();
        assert!(mean.abs() < 0.15 && (sd - 2.0).abs() < 0.15, "mean {mean} sd {sd}");
        let nan = [Fault {
            at_s: 0.0,
            kind: FaultKind::SensorNan {
                signal: Signal::VehicleSpeed,
            },
        }];
        assert!(Sensors::new(&nan).measure(0.0, 1.0, 1.0, 1.0).v_mps.is_nan());
    }
}
