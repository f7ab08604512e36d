//! The fault sweep (issue 10): every fault kind at several severities and onsets, with every
//! strategy, on hard stops, each judged against the same stop without the fault.
//!
//! Per case a control period is *short beyond the baseline* when the braking torque missing
//! at the wheels (demand − friction front − friction rear − the motor's braking wheel torque)
//! exceeds what the baseline misses by more than 5 % of the demand, while the car is above the
//! regen fade band (> 3 m/s), the demand exceeds 50 N·m and ABS is idle. The baseline is the same stop without
//! the fault, matched *at the same speed* (every stop is briefly short near standstill, where the regen
//! fade hands the last of the motor's share to the lagging friction brakes; a fault shifts
//! when that happens, not at which speed). Before brake onset the baseline is matched by
//! time (the speed is constant there).
//! - `excess_short_s`: time short beyond the baseline after the onset, s;
//! - `recovered_after_s`: from the onset to the end of the last such period, s (the goal:
//!   within 3·τ_h, the friction brake's own response);
//! - `max_excess_nm`: the largest torque missing beyond the baseline's, N·m.

use crate::config::{Road, VehicleConfig};
use crate::error::Result;
use crate::fault::{Axle, Fault, FaultKind, Signal};
use crate::settings::{SimSettings, StopSpec};
use crate::sim::{run_stop, Sample};
use crate::strategy::StrategyKind;
use crate::units::kmh_to_mps;
use crate::vehicle_model::VehicleModel;
use serde::Serialize;

/// Braking demand above which a shortfall counts, N·m.
const MIN_DEMAND_NM: f64 = 50.0;
/// Speed above which a shortfall counts, m/s: the top of the regen fade band (SPEC §8). Below
/// it every stop hands the motor's share to the lagging friction brakes, and a fault only
/// shifts that hand-over by a period or two; the sweep does not judge it.
const MIN_SPEED_MPS: f64 = 3.0;
/// Delivered share of the demand below which a period is short.
const SHORT_SHARE: f64 = 0.95;

/// One case of the sweep and what it did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepCase {
    /// The stop, e.g. `80 km/h z=0.3`.
    pub stop: String,
    /// Strategy name.
    pub strategy: String,
    /// The fault (kind, severity, onset).
    pub fault: Fault,
    /// Onset relative to brake onset, s (negative: before the demand rises).
    pub onset_after_brake_s: f64,
    /// Time short beyond the baseline after the onset, s.
    pub excess_short_s: f64,
    /// From the onset to the end of the last period short beyond the baseline, s.
    pub recovered_after_s: f64,
    /// Largest torque missing beyond the baseline's, N·m.
    pub max_excess_nm: f64,
    /// When the brake ECU detected a fault, s since the onset (`None`: not detected).
    pub detected_after_s: Option<f64>,
    /// Stopping distance, m, and the baseline's.
    pub stopping_distance_m: [f64; 2],
    /// What a car braking with friction alone (the `friction` strategy, no fault) is short in
    /// the same stop, s (more than 5 % of the demand, counted as above): the lag of its
    /// hydraulic brakes behind the rising demand. A fault that leaves only friction braking
    /// from brake onset on cannot do better than this.
    pub friction_only_short_s: f64,
}

impl SweepCase {
    /// Whether this case is short no longer than the friction-only car in the same stop (plus
    /// one control period): for a fault by the end of the demand ramp, one that leaves the car
    /// braking as a conventional one does (`brakeblend faults` classifies those so).
    pub fn within_friction_only(&self) -> bool {
        self.excess_short_s <= self.friction_only_short_s + settings_dt() + 1e-9
    }

    /// Whether braking came back later than `limit_s` after the onset (recovery ends are sums
    /// of control periods: compared with a round-off margin).
    pub fn is_late(&self, limit_s: f64) -> bool {
        self.recovered_after_s > limit_s + 1e-9
    }

    /// Whether the fault starts by the end of the demand ramp (`ramp_end_s` after brake onset)
    /// and the case is short no longer than the friction-only car
    /// ([`SweepCase::within_friction_only`]): a conventional car's brake lag.
    pub fn explained_by_friction_only(&self, ramp_end_s: f64) -> bool {
        self.onset_after_brake_s <= ramp_end_s && self.within_friction_only()
    }
}

/// One fault kind's cases of a sweep, summarised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindSummary {
    /// The fault kind (`FaultKind::name`).
    pub kind: &'static str,
    /// Cases of this kind.
    pub cases: usize,
    /// Cases short beyond the baseline later than the limit after the onset.
    pub late: usize,
    /// Of those, the ones explained by the friction-only car's lag.
    pub explained: usize,
    /// Longest time short beyond the baseline in one case, s.
    pub longest_short_s: f64,
    /// The same over the late cases not so explained, s (0 if none).
    pub longest_short_unexplained_s: f64,
}

/// Per fault kind, in the order the kinds first appear in `cases`: how many cases recover
/// later than `limit_s`, how many of those the friction-only car's lag explains (fault by
/// `ramp_end_s` after brake onset), and the longest shortfalls.
pub fn summarize(cases: &[SweepCase], limit_s: f64, ramp_end_s: f64) -> Vec<KindSummary> {
    let mut out: Vec<KindSummary> = Vec::new();
    for c in cases {
        let kind = c.fault.kind.name();
        let i = match out.iter().position(|k| k.kind == kind) {
            Some(i) => i,
            None => {
                out.push(KindSummary {
                    kind,
                    cases: 0,
                    late: 0,
                    explained: 0,
                    longest_short_s: 0.0,
                    longest_short_unexplained_s: 0.0,
                });
                out.len() - 1
            }
        };
        let k = &mut out[i];
        k.cases += 1;
        k.longest_short_s = k.longest_short_s.max(c.excess_short_s);
        if c.is_late(limit_s) {
            k.late += 1;
            if c.explained_by_friction_only(ramp_end_s) {
                k.explained += 1;
            } else {
                k.longest_short_unexplained_s = k.longest_short_unexplained_s.max(c.excess_short_s);
            }
        }
    }
    out
}

/// The sweep's grid: faults (kind and severities), onsets, strategies, stops.
#[derive(Debug, Clone)]
pub struct SweepGrid {
    /// The fault kinds with their severities.
    pub faults: Vec<FaultKind>,
    /// Onsets relative to brake onset, s.
    pub onsets_s: Vec<f64>,
    /// Strategies.
    pub strategies: Vec<StrategyKind>,
    /// Stops (start speed km/h, intensity z) on a dry road at SOC 0.5.
    pub stops: Vec<(f64, f64)>,
}

impl SweepGrid {
    /// The full sweep: 18 fault cases × 6 onsets (before, during and just after the 0.3 s
    /// demand ramp, mid-stop, late, near standstill) × the 4 strategies of
    /// [`StrategyKind::COMPARISON`] × 2 stops.
    pub fn full() -> Self {
        use FaultKind::*;
        let mut faults = vec![MotorUnavailable, ChargeRefused, NmpcBudgetExhausted];
        faults.extend([30.0, 100.0, 200.0].map(|cap_nm| MotorCapped { cap_nm }));
        for axle in [Axle::Front, Axle::Rear] {
            faults.push(WheelSpeedStuck { axle });
            faults.extend([0.8, 1.1].map(|factor| WheelSpeedBias { axle, factor }));
            faults.extend([0.3, 1.0].map(|std_radps| WheelSpeedNoise {
                axle,
                std_radps,
                seed: 3,
            }));
        }
        faults.extend([0.8, 1.2].map(|factor| SpeedEstimateFactor { factor }));
        faults.push(SensorNan {
            signal: Signal::WheelFront,
        });
        Self {
            faults,
            onsets_s: vec![-0.2, 0.15, 0.4, 1.5, 3.0, 5.0],
            strategies: StrategyKind::COMPARISON.to_vec(),
            stops: vec![(80.0, 0.3), (100.0, 0.8)],
        }
    }

    /// A reduced sweep for the test suite: both stops, every fault kind, three onsets (during
    /// the ramp, just after it, mid-stop).
    pub fn reduced() -> Self {
        let mut g = Self::full();
        g.onsets_s = vec![0.15, 0.4, 1.5];
        g
    }

    /// Number of cases.
    pub fn len(&self) -> usize {
        self.stops.len() * self.strategies.len() * self.onsets_s.len() * self.faults.len()
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Per control-period sample: (time s, shortfall N·m or `None` where it does not count).
fn shortfalls(series: &[Sample]) -> Vec<(f64, Option<f64>)> {
    series
        .iter()
        .map(|s| {
            let counts = s.demand_nm > MIN_DEMAND_NM
                && kmh_to_mps(s.speed_kmh) > MIN_SPEED_MPS
                && s.abs_front == 0.0
                && s.abs_rear == 0.0;
            let delivered = s.friction_front_nm + s.friction_rear_nm + (-s.motor_wheel_torque_nm).max(0.0);
            (s.time_s, counts.then_some(s.demand_nm - delivered))
        })
        .collect()
}

/// One stop with `strategy` and `faults`, recorded at the control period.
fn stop_run(
    car: &VehicleConfig,
    spec: &StopSpec,
    strategy: StrategyKind,
    faults: Vec<Fault>,
) -> Result<crate::sim::RunOutput> {
    let settings = SimSettings {
        soc0: 0.5,
        road: Road::Dry,
        faults,
        ..SimSettings::default()
    };
    let mut s = strategy.build(&VehicleModel::new(car, settings.road)?);
    run_stop(car, spec, s.as_mut(), &settings)
}

/// Runs `grid` on `car` (in parallel over its cases with rayon); each case with its baseline.
pub fn run(car: &VehicleConfig, grid: &SweepGrid, progress: &(dyn Fn() + Sync)) -> Result<Vec<SweepCase>> {
    use rayon::prelude::*;
    let stop_spec = |kmh: f64, z: f64| StopSpec {
        from_kmh: kmh,
        intensity: z,
        ..StopSpec::default()
    };
    // The friction-only car's own shortfall per stop (the reference for faults that leave
    // friction alone braking).
    let mut friction_only = Vec::new();
    for &(kmh, z) in &grid.stops {
        let out = stop_run(car, &stop_spec(kmh, z), StrategyKind::Friction, Vec::new())?;
        let n = shortfalls(&out.series)
            .iter()
            .zip(&out.series)
            .filter(|((_, d), s)| d.is_some_and(|d| d > (1.0 - SHORT_SHARE) * s.demand_nm))
            .count();
        friction_only.push(n as f64 * settings_dt());
    }
    let mut jobs = Vec::new();
    for (i, &(kmh, z)) in grid.stops.iter().enumerate() {
        for &k in &grid.strategies {
            jobs.push((kmh, z, k, friction_only[i]));
        }
    }
    let per_job: Vec<Result<Vec<SweepCase>>> = jobs
        .par_iter()
        .map(|&(kmh, z, k, friction_only_short_s)| {
            let spec = stop_spec(kmh, z);
            let base = stop_run(car, &spec, k, Vec::new())?;
            let base_short = shortfalls(&base.series);
            // The baseline's braking phase by speed (falling): (v, shortfall) after onset.
            let braking: Vec<(f64, Option<f64>)> = base
                .series
                .iter()
                .zip(&base_short)
                .filter(|(s, _)| s.time_s >= spec.onset_s)
                .map(|(s, b)| (kmh_to_mps(s.speed_kmh), b.1))
                .collect();
            let at_speed = |v: f64| -> Option<f64> {
                // First sample at or below v (the speed falls monotonically while braking).
                let i = braking.partition_point(|b| b.0 > v);
                braking.get(i.min(braking.len().saturating_sub(1))).and_then(|b| b.1)
            };
            let base_dist = base.summary.stop.as_ref().map_or(0.0, |s| s.stopping_distance_m);
            let mut cases = Vec::new();
            for &onset in &grid.onsets_s {
                for &kind in &grid.faults {
                    if matches!(kind, FaultKind::NmpcBudgetExhausted) && k != StrategyKind::Nmpc {
                        continue;
                    }
                    let fault = Fault {
                        at_s: spec.onset_s + onset,
                        kind,
                    };
                    let out = stop_run(car, &spec, k, vec![fault])?;
                    progress();
                    let short = shortfalls(&out.series);
                    let (mut excess_s, mut last, mut worst) = (0.0, None, 0.0_f64);
                    for (i, &(t, d)) in short.iter().enumerate() {
                        if t < fault.at_s {
                            continue;
                        }
                        let Some(d) = d else { continue };
                        let base_d = if t < spec.onset_s {
                            base_short.get(i).and_then(|b| b.1)
                        } else {
                            at_speed(kmh_to_mps(out.series[i].speed_kmh))
                        }
                        .unwrap_or(0.0);
                        let demand = out.series[i].demand_nm;
                        // Short beyond the baseline: the fault takes away more than 5 % of the
                        // demand on top of what the baseline misses at that speed.
                        if d - base_d.max(0.0) > (1.0 - SHORT_SHARE) * demand {
                            excess_s += settings_dt();
                            last = Some(t);
                        }
                        worst = worst.max(d - base_d.max(0.0));
                    }
                    let f = &out.summary.faults[0];
                    cases.push(SweepCase {
                        stop: format!("{kmh} km/h z={z}"),
                        strategy: k.name().to_string(),
                        fault,
                        onset_after_brake_s: onset,
                        excess_short_s: excess_s,
                        recovered_after_s: last.map_or(0.0, |t| t - fault.at_s),
                        max_excess_nm: worst.max(0.0),
                        detected_after_s: f.detected_at_s.map(|d| d - fault.at_s),
                        stopping_distance_m: [
                            out.summary.stop.as_ref().map_or(0.0, |s| s.stopping_distance_m),
                            base_dist,
                        ],
                        friction_only_short_s,
                    });
                }
            }
            Ok(cases)
        })
        .collect();
    let mut all = Vec::new();
    for r in per_job {
        all.extend(r?);
    }
    Ok(all)
}

/// The control (and recording) period of the sweep's runs, s.
fn settings_dt() -> f64 {
    SimSettings::default().record_dt_s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(kind: FaultKind, onset: f64, excess: f64, recovered: f64) -> SweepCase {
        SweepCase {
            stop: "80 km/h z=0.3".into(),
            strategy: "series".into(),
            fault: Fault {
                at_s: 0.5 + onset,
                kind,
            },
            onset_after_brake_s: onset,
            excess_short_s: excess,
            recovered_after_s: recovered,
            max_excess_nm: 0.0,
            detected_after_s: None,
            stopping_distance_m: [0.0; 2],
            friction_only_short_s: 0.42,
        }
    }

    /// The summary's classes by hand: late means recovered beyond the limit (0.24 s exactly,
    /// a sum of periods, is not late), explained means onset by the ramp's end and short no
    /// longer than the friction-only car plus one period (0.43 s).
    #[test]
    fn the_summary_counts_late_and_explained_cases_by_kind() {
        let m = FaultKind::MotorUnavailable;
        let c = FaultKind::ChargeRefused;
        let cases = vec![
            case(m, -0.2, 0.43, 0.6),      // late, explained
            case(m, -0.2, 0.44, 0.65),     // late, one period too long
            case(m, 0.4, 0.2, 0.1 + 0.14), // 0.24 s: not late
            case(c, 0.4, 0.02, 3.0),       // late, after the ramp: not explained
            case(c, 0.3, 0.1, 0.5),        // late, at the ramp's end: explained
        ];
        let s = summarize(&cases, 0.24, 0.3);
        assert_eq!(s.len(), 2);
        assert_eq!(
            (s[0].kind, s[0].cases, s[0].late, s[0].explained),
            ("motor_unavailable", 3, 2, 1)
        );
        assert_eq!((s[0].longest_short_s, s[0].longest_short_unexplained_s), (0.44, 0.44));
        assert_eq!(
            (s[1].kind, s[1].cases, s[1].late, s[1].explained),
            ("charge_refused", 2, 2, 1)
        );
        assert_eq!((s[1].longest_short_s, s[1].longest_short_unexplained_s), (0.1, 0.02));
    }
}
