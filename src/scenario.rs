//! Named scenarios (SPEC §7): the paper's WLTC test and hard stop, their road variants, a
//! μ-jump stop and the battery cases where the charge limit binds.

use crate::config::{Road, VehicleConfig};
use crate::cycle::Cycle;
use crate::error::{Error, Result};
use crate::fault::{Axle, Fault, FaultKind, Signal};
use crate::sim::{ClosedLoop, RoadSwitch, RunOutput, SampleSink, SimSettings, StopSpec};
use crate::strategy::Strategy;
use crate::vehicle_model::VehicleModel;

/// What a scenario runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioKind {
    /// A drive cycle followed by the driver model (embedded cycle name).
    Cycle(&'static str),
    /// A hard stop.
    Stop(StopSpec),
}

/// A named scenario: run kind, road, initial SOC and battery/road conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name on the command line (`--scenario NAME`).
    pub name: &'static str,
    /// One-line description, as `brakeblend scenarios` lists it and reports show it.
    pub description: &'static str,
    /// Drive cycle or hard stop.
    pub kind: ScenarioKind,
    /// Road preset at the start of the run.
    pub road: Road,
    /// Initial state of charge, fraction in [0, 1].
    pub soc0: f64,
    /// Road change during the run (μ-jump).
    pub road_switch: Option<RoadSwitch>,
    /// Pack temperature override, °C (cold pack).
    pub battery_temperature_c: Option<f64>,
    /// Injected faults (fault scenarios).
    pub faults: Vec<Fault>,
}

const PAPER_STOP: StopSpec = StopSpec {
    from_kmh: 100.0,
    intensity: 0.8,
    ramp_s: 0.3,
    onset_s: 0.5,
    hold_deceleration: false,
};

fn cycle(name: &'static str, description: &'static str, road: Road, soc0: f64) -> Scenario {
    Scenario {
        name,
        description,
        kind: ScenarioKind::Cycle("wltc3b"),
        road,
        soc0,
        road_switch: None,
        battery_temperature_c: None,
        faults: Vec::new(),
    }
}

/// The fault scenarios' stop: 80 km/h at z = 0.3 on a dry road, where regeneration carries
/// most of the demand, with the fault 1.5 s into the run (1 s after brake onset).
const FAULT_STOP: StopSpec = StopSpec {
    from_kmh: 80.0,
    intensity: 0.3,
    ramp_s: 0.3,
    onset_s: 0.5,
    hold_deceleration: false,
};

/// Onset of the fault in the fault scenarios, s since the start of the run.
pub const FAULT_AT_S: f64 = 1.5;

fn fault_stop(name: &'static str, description: &'static str, kind: FaultKind) -> Scenario {
    Scenario {
        name,
        description,
        kind: ScenarioKind::Stop(FAULT_STOP),
        road: Road::Dry,
        soc0: 0.5,
        road_switch: None,
        battery_temperature_c: None,
        faults: vec![Fault { at_s: FAULT_AT_S, kind }],
    }
}

fn stop(name: &'static str, description: &'static str, road: Road) -> Scenario {
    Scenario {
        name,
        description,
        kind: ScenarioKind::Stop(PAPER_STOP),
        road,
        soc0: 0.8,
        road_switch: None,
        battery_temperature_c: None,
        faults: Vec::new(),
    }
}

/// Every named scenario, in the order `brakeblend scenarios` lists them.
pub fn all() -> Vec<Scenario> {
    vec![
        cycle(
            "wltc",
            "the paper's WLTC test: WLTC 3b, SOC 0.80, dry road",
            Road::Dry,
            0.8,
        ),
        cycle("wltc-wet", "WLTC 3b, SOC 0.80, wet road", Road::Wet, 0.8),
        cycle("wltc-snow", "WLTC 3b, SOC 0.80, snow", Road::Snow, 0.8),
        cycle("wltc-ice", "WLTC 3b, SOC 0.80, ice", Road::Ice, 0.8),
        cycle(
            "wltc-high-soc",
            "WLTC 3b from SOC 0.95, dry: the charge limit binds",
            Road::Dry,
            0.95,
        ),
        Scenario {
            // At 10 °C the limit (122 A at SOC 0.8) stays above the WLTC's largest charge
            // current (93 A with `series`); at 0 °C it is 360 A × 0.136 = 49 A and binds.
            battery_temperature_c: Some(0.0),
            ..cycle(
                "wltc-cold",
                "WLTC 3b, SOC 0.80, dry, pack at 0 °C: charge limit 49 A, regeneration capped",
                Road::Dry,
                0.8,
            )
        },
        stop("stop", "the paper's hard stop: 100 km/h, z = 0.8, dry road", Road::Dry),
        stop("stop-wet", "hard stop 100 km/h, z = 0.8, wet road", Road::Wet),
        stop(
            "stop-snow",
            "hard stop 100 km/h, z = 0.8, snow (demand beyond adhesion: ABS)",
            Road::Snow,
        ),
        stop(
            "stop-ice",
            "hard stop 100 km/h, z = 0.8, ice (demand beyond adhesion: ABS)",
            Road::Ice,
        ),
        Scenario {
            // Halfway in distance of a uniform stop is where v² = v₀²/2.
            road_switch: Some(RoadSwitch {
                below_speed_mps: crate::units::kmh_to_mps(100.0) / std::f64::consts::SQRT_2,
                road: Road::Ice,
            }),
            ..stop(
                "stop-mu-jump",
                "hard stop 100 km/h, z = 0.8, dry then ice from halfway (v = v0/sqrt 2)",
                Road::Dry,
            )
        },
        fault_stop(
            "fault-motor",
            "80 km/h stop at z = 0.3, dry: the motor gives no torque from 1.5 s",
            FaultKind::MotorUnavailable,
        ),
        fault_stop(
            "fault-motor-cap",
            "80 km/h stop at z = 0.3, dry: motor torque capped at 30 N m from 1.5 s",
            FaultKind::MotorCapped { cap_nm: 30.0 },
        ),
        fault_stop(
            "fault-charge",
            "80 km/h stop at z = 0.3, dry: the battery refuses charge from 1.5 s",
            FaultKind::ChargeRefused,
        ),
        fault_stop(
            "fault-wheel-stuck",
            "80 km/h stop at z = 0.3, dry: front wheel-speed sensor stuck from 1.5 s",
            FaultKind::WheelSpeedStuck { axle: Axle::Front },
        ),
        fault_stop(
            "fault-wheel-bias",
            "80 km/h stop at z = 0.3, dry: front wheel-speed sensor reads 1.4x from 1.5 s",
            FaultKind::WheelSpeedBias {
                axle: Axle::Front,
                factor: 1.4,
            },
        ),
        fault_stop(
            "fault-wheel-noise",
            "80 km/h stop at z = 0.3, dry: noise of 8 rad/s on the front wheel-speed sensor from 1.5 s",
            FaultKind::WheelSpeedNoise {
                axle: Axle::Front,
                std_radps: 8.0,
                seed: 7,
            },
        ),
        fault_stop(
            "fault-speed-estimate",
            "80 km/h stop at z = 0.3, dry: vehicle-speed estimate reads 0.6x from 1.5 s",
            FaultKind::SpeedEstimateFactor { factor: 0.6 },
        ),
        fault_stop(
            "fault-nmpc-budget",
            "80 km/h stop at z = 0.3, dry: every NMPC solve runs out of budget from 1.5 s",
            FaultKind::NmpcBudgetExhausted,
        ),
        fault_stop(
            "fault-nan",
            "80 km/h stop at z = 0.3, dry: the vehicle-speed signal reads NaN from 1.5 s",
            FaultKind::SensorNan {
                signal: Signal::VehicleSpeed,
            },
        ),
    ]
}

/// The scenario called `name`.
pub fn find(name: &str) -> Result<Scenario> {
    all()
        .into_iter()
        .find(|s| s.name == name)
        .ok_or_else(|| Error::Unknown {
            what: "scenario",
            name: name.to_string(),
            known: all().iter().map(|s| s.name).collect::<Vec<_>>().join(", "),
        })
}

impl Scenario {
    /// The car for this scenario (pack temperature applied).
    pub fn vehicle(&self, base: &VehicleConfig) -> VehicleConfig {
        let mut car = base.clone();
        if let Some(t) = self.battery_temperature_c {
            car.battery.temperature_c = t;
        }
        car
    }

    /// The simulation settings for this scenario over `base` (road, SOC, road switch; its
    /// faults and those of `base`).
    pub fn settings(&self, base: &SimSettings) -> SimSettings {
        SimSettings {
            road: self.road,
            soc0: self.soc0,
            road_switch: self.road_switch,
            faults: self.faults.iter().chain(base.faults.iter()).copied().collect(),
            ..base.clone()
        }
    }

    /// Whether this is a hard stop.
    pub fn is_stop(&self) -> bool {
        matches!(self.kind, ScenarioKind::Stop(_))
    }

    /// Runs the scenario with the strategy `build` makes for the scenario's car.
    pub fn run(
        &self,
        base_car: &VehicleConfig,
        base: &SimSettings,
        build: &dyn Fn(&VehicleModel) -> Result<Box<dyn Strategy>>,
    ) -> Result<RunOutput> {
        self.run_with_sink(base_car, base, build, None)
    }

    /// As [`Scenario::run`], with the recorded samples also sent to `sink` as they come
    /// ([`ClosedLoop::with_sink`]).
    pub fn run_with_sink(
        &self,
        base_car: &VehicleConfig,
        base: &SimSettings,
        build: &dyn Fn(&VehicleModel) -> Result<Box<dyn Strategy>>,
        sink: Option<Box<dyn SampleSink>>,
    ) -> Result<RunOutput> {
        let car = self.vehicle(base_car);
        let settings = self.settings(base);
        let mut run = ClosedLoop::new(&car, &settings)?.with_scenario(self.name);
        if let Some(sink) = sink {
            run = run.with_sink(sink);
        }
        let mut strategy = build(run.ecu_model())?;
        match &self.kind {
            ScenarioKind::Cycle(name) => run.run_cycle(&Cycle::embedded(name)?, strategy.as_mut()),
            ScenarioKind::Stop(spec) => run.run_stop(spec, strategy.as_mut()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        let all = all();
        for s in &all {
            assert_eq!(find(s.name).unwrap(), *s);
            assert_eq!(all.iter().filter(|o| o.name == s.name).count(), 1);
        }
        let e = find("nope").unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("stop-mu-jump"), "{e}");
    }

    #[test]
    fn cold_pack_charges_at_a_fifth_of_the_limit_and_high_soc_starts_at_095() {
        let base = VehicleConfig::default();
        let cold = find("wltc-cold").unwrap().vehicle(&base);
        assert_eq!(cold.battery.temperature_c, 0.0);
        let warm = crate::plant::battery::Battery::new(&base.battery);
        let coldb = crate::plant::battery::Battery::new(&cold.battery);
        assert!((coldb.table_charge_limit(0.3) - 0.2 * warm.table_charge_limit(0.3)).abs() < 1e-9);
        // SOC 0.8 (the scenario's start): 360 A × 0.136 = 48.96 A, under V_max's 162 A.
        assert!((coldb.max_charge_current(0.8) - 48.96).abs() < 1e-9);
        assert_eq!(
            find("wltc-high-soc").unwrap().settings(&SimSettings::default()).soc0,
            0.95
        );
    }
}
