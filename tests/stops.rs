//! Hard stops with ABS (issue 4): dry 0.8 g without wheel lock, ice at the μ limit, μ-jump.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::plant::Plant;
use brakeblend::scenario;
use brakeblend::sim::{run_stop, RunOutput, SimSettings, StopSpec};
use brakeblend::strategy::StrategyKind;
use brakeblend::units::{kmh_to_mps, G};
use brakeblend::vehicle_model::VehicleModel;

fn stop(road: Road, kind: StrategyKind) -> RunOutput {
    let car = VehicleConfig::default();
    let settings = SimSettings {
        road,
        ..SimSettings::default()
    };
    let mut s = kind.build(&VehicleModel::new(&car, road).unwrap());
    run_stop(&car, &StopSpec::default(), s.as_mut(), &settings).unwrap()
}

/// μ-limited ideal stop from v₀ with every axle at the road's peak μ plus rolling resistance and
/// drag: x = m/(2c)·ln(1 + c·v₀²/(m·(μ + f_r)·g)).
fn ideal_distance(road: Road, v0: f64) -> f64 {
    let car = VehicleConfig::default();
    let p = Plant::new(&car, road).unwrap();
    let (_, mu) = p.tire.peak();
    distance_at_mu(&car, &p, mu, v0)
}

/// Distance from `v0` to rest with every axle at the adhesion `mu`, drag and rolling
/// resistance: m·v·dv/dx = −(μ + f_r)·m·g − c·v² gives x = m/(2c)·ln(1 + c·v0²/((μ + f_r)·m·g)).
fn distance_at_mu(car: &VehicleConfig, p: &Plant, mu: f64, v0: f64) -> f64 {
    let m = car.body.mass_kg;
    let c = p.body.aero_coeff;
    m / (2.0 * c) * (1.0 + c * v0 * v0 / (m * (mu + car.body.rolling_resistance) * G)).ln()
}

/// The car's translational mass plus the wheels' and rotor's inertia reflected to the road,
/// m + (J₁ + J₂)/R_t², kg (SPEC §3): what an open-loop brake torque decelerates.
fn effective_mass(car: &VehicleConfig) -> f64 {
    let p = Plant::new(car, Road::Dry).unwrap();
    car.body.mass_kg + (p.inertia_front + p.inertia_rear) / (car.wheels.tire_radius_m.powi(2))
}

/// Distance to slow from `vb` to `ve` under a constant wheel braking torque z·m·g·R_t with drag
/// c·v² and rolling resistance, by hand: m_eff·v·dv/dx = −(z·m·g + f_r·m·g + c·v²) gives
/// x = m_eff/(2c)·ln((K + c·vb²)/(K + c·ve²)), K = (z + f_r)·m·g. Tyre slip is neglected
/// (ω̇ = v̇/R_t).
fn hand_distance(car: &VehicleConfig, z: f64, vb: f64, ve: f64) -> f64 {
    let p = Plant::new(car, Road::Dry).unwrap();
    let m = car.body.mass_kg;
    let c = p.body.aero_coeff;
    let k = (z + car.body.rolling_resistance) * m * G;
    effective_mass(car) / (2.0 * c) * ((k + c * vb * vb) / (k + c * ve * ve)).ln()
}

/// SPEC §7's stop is open loop: the demand ramps to z·m·g·R_t and holds. Where the demand is
/// delivered (friction, series, nmpc: every wheel torque the driver asks for reaches the road),
/// MFDD and the stopping distance follow from the demand by hand (`hand_distance`); nothing in
/// the loop holds the deceleration at z·g, so a strategy that loses braking shows it.
#[test]
fn dry_08g_open_loop_stop_delivers_what_the_demand_allows_by_hand() {
    let v0 = kmh_to_mps(100.0);
    let car = VehicleConfig::default();
    let z = 0.8;
    let (vb, ve) = (0.8 * v0, 0.1 * v0);
    let mfdd_hand = (vb * vb - ve * ve) / (2.0 * hand_distance(&car, z, vb, ve));
    // Onset to full demand: the ramp (0.3 s, mean half) and the hydraulic lag τ_h at ≈ v₀,
    // then the hand deceleration from v₀ to 0.
    let spec = StopSpec::default();
    let distance_hand = v0 * (0.5 * spec.ramp_s + car.brakes.time_constant_s) + hand_distance(&car, z, v0, 0.0);
    for kind in [StrategyKind::Friction, StrategyKind::Series, StrategyKind::Nmpc] {
        let out = stop(Road::Dry, kind);
        let s = &out.summary;
        let m = s.stop.as_ref().unwrap();
        assert_eq!(m.demand, "open_loop");
        assert!(m.stopped, "{kind}");
        assert_eq!(s.wheel_lock_s, 0.0, "{kind}: a wheel locked");
        // Friction alone delivers the demand (within 1 %). Series-type blending over-brakes
        // slightly: as the speed falls the motor's envelope and so its share rise, and the
        // hydraulic torque (τ_h = 80 ms) is withdrawn late, so demand + 1–1.5 % reaches the road.
        let over = if kind == StrategyKind::Friction { 0.01 } else { 0.02 };
        assert!(
            m.mfdd_mps2 > 0.99 * mfdd_hand && m.mfdd_mps2 < (1.0 + over) * mfdd_hand,
            "{kind}: MFDD {} vs {mfdd_hand} by hand",
            m.mfdd_mps2
        );
        assert!(
            (m.stopping_distance_m - distance_hand).abs() < 0.02 * distance_hand,
            "{kind}: {} m vs {distance_hand} m by hand",
            m.stopping_distance_m
        );
    }
}

/// `parallel` does not make up its motor's shortfall (SPEC §5): open loop, its MFDD falls short
/// of what the demand allows, and never below what friction alone delivers ((1 − r_par)·z).
#[test]
fn parallel_loses_deceleration_open_loop_but_not_below_its_friction_share() {
    let v0 = kmh_to_mps(100.0);
    let car = VehicleConfig::default();
    let r = car.calibration.parallel_regen_share;
    let (vb, ve) = (0.8 * v0, 0.1 * v0);
    let mfdd = |z: f64| (vb * vb - ve * ve) / (2.0 * hand_distance(&car, z, vb, ve));
    let out = stop(Road::Dry, StrategyKind::Parallel);
    let m = out.summary.stop.as_ref().unwrap();
    assert!(m.mfdd_mps2 < 0.9 * mfdd(0.8), "MFDD {}", m.mfdd_mps2);
    assert!(m.mfdd_mps2 > mfdd((1.0 - r) * 0.8), "MFDD {}", m.mfdd_mps2);
}

/// The reported stopping distance and time against the recorded speed trace: the trapezoid
/// integral of the 100 Hz speed from the brake onset to the first standstill sample, and the
/// speed trace itself against the integral of the recorded deceleration.
#[test]
fn stopping_distance_matches_the_integral_of_the_recorded_speed_and_deceleration() {
    for kind in StrategyKind::BASELINES {
        let out = stop(Road::Wet, kind);
        let m = out.summary.stop.as_ref().unwrap();
        let onset = m.brake_onset_s;
        assert!((onset - StopSpec::default().onset_s).abs() < 1e-9, "onset {onset}");
        let xs: Vec<_> = out.series.iter().filter(|x| x.time_s >= onset - 1e-9).collect();
        let mut dist = 0.0;
        let mut v_from_accel = xs[0].speed_kmh / 3.6;
        let mut worst_v_err: f64 = 0.0;
        for w in xs.windows(2) {
            let dt = w[1].time_s - w[0].time_s;
            dist += 0.5 * (w[0].speed_kmh + w[1].speed_kmh) / 3.6 * dt;
            v_from_accel += w[1].accel_mps2 * dt;
            worst_v_err = worst_v_err.max((v_from_accel - w[1].speed_kmh / 3.6).abs());
            if w[1].speed_kmh == 0.0 {
                break;
            }
        }
        assert!(
            (dist - m.stopping_distance_m).abs() < 0.002 * m.stopping_distance_m,
            "{kind}: reported {} m, trace integral {dist} m",
            m.stopping_distance_m
        );
        // Decimated 10:1, the recorded acceleration integrates to the speed within 0.2 m/s.
        assert!(worst_v_err < 0.2, "{kind}: speed vs ∫a dt off by {worst_v_err} m/s");
    }
}

/// Issue 4 asks for 15 % of the μ-limited ideal; the ABS (sampled every 1 ms, its cap's mean
/// applied over each step) gets within 5.6 %, so 8 % guards it. (Before the cap's mean, the
/// step's end cap ran half a step ahead of the valves and the stop read 2.4 % over the ideal.)
#[test]
fn ice_stop_abs_keeps_wheels_turning_and_stops_near_the_mu_limit() {
    let v0 = kmh_to_mps(100.0);
    let ideal = ideal_distance(Road::Ice, v0);
    for kind in [StrategyKind::Friction, StrategyKind::Series] {
        let out = stop(Road::Ice, kind);
        let m = out.summary.stop.as_ref().unwrap();
        assert!(m.stopped);
        // The summary's own ideal (`Plant::adhesion_limited_stop_distance`) is this formula.
        let reported = m.adhesion_limited_distance_m.unwrap();
        assert!((reported - ideal).abs() < 1e-9 * ideal, "{reported} vs {ideal}");
        assert_eq!(out.summary.wheel_lock_s, 0.0, "{kind}: a wheel locked");
        assert!(m.abs_active_s > 10.0, "{kind}: ABS active only {} s", m.abs_active_s);
        assert!(
            m.stopping_distance_m < 1.08 * ideal && m.stopping_distance_m > ideal,
            "{kind}: {} m vs ideal {ideal} m",
            m.stopping_distance_m
        );
    }
    // Without ABS the wheels lock, and the car slides at the locked tyre's μ(s = −1): by hand,
    // the ideal's formula at that μ, which the stop exceeds only by the 0.3 s ramp's share.
    // On this ice set the sliding μ is 96 % of the peak (E = 1 flattens the curve), so the
    // locked stop is *shorter* than the ABS's hunting one (349.0 against 353.7 m): ABS buys
    // the turning wheels (steerability, which this longitudinal model does not have), not
    // distance. A test that wanted the locked stop longer would pin the ABS's old half-step
    // lead (the cap applied at its step's end value), not physics.
    let mut car = VehicleConfig::default();
    car.brakes.abs_enabled = false;
    let settings = SimSettings {
        road: Road::Ice,
        ..SimSettings::default()
    };
    let mut s = StrategyKind::Friction.build(&VehicleModel::new(&car, Road::Ice).unwrap());
    let locked = run_stop(&car, &StopSpec::default(), s.as_mut(), &settings).unwrap();
    assert!(locked.summary.wheel_lock_s > 10.0);
    let p = Plant::new(&car, Road::Ice).unwrap();
    let mu_slide = p.tire.mu_and_slope(-1.0).0.abs();
    let (_, mu_peak) = p.tire.peak();
    assert!(mu_slide < mu_peak && mu_slide > 0.9 * mu_peak, "sliding μ {mu_slide}");
    let sliding = distance_at_mu(&car, &p, mu_slide, v0);
    let l = locked.summary.stop.unwrap().stopping_distance_m;
    assert!(
        l > sliding && l < 1.02 * sliding,
        "locked {l} m, sliding by hand {sliding} m"
    );
}

#[test]
fn mu_jump_front_slip_recovers_below_the_limit_within_half_a_second() {
    let sc = scenario::find("stop-mu-jump").unwrap();
    let car = VehicleConfig::default();
    let switch = sc.road_switch.unwrap();
    let ice_limit = car.roads.ice.slip_limit;
    for kind in StrategyKind::BASELINES {
        let out = sc.run(&car, &SimSettings::default(), &|p| Ok(kind.build(p))).unwrap();
        let series = &out.series;
        let jump = series
            .iter()
            .find(|x| x.speed_kmh / 3.6 <= switch.below_speed_mps)
            .unwrap()
            .time_s;
        let worst = series
            .iter()
            .filter(|x| x.time_s > jump && x.time_s < jump + 0.5)
            .map(|x| x.slip_front)
            .fold(0.0, f64::min);
        // The dry road's brake torque (≈ 0.8 g) is eight times the ice's grip: the front slip
        // must pass the ice limit right after the jump (within 0.1 s; it does after 0.03 s)...
        let first_out = series
            .iter()
            .find(|x| x.time_s > jump && x.slip_front < -ice_limit)
            .unwrap_or_else(|| panic!("{kind}: front slip never passed −{ice_limit} (worst {worst})"));
        assert!(
            first_out.time_s - jump < 0.1,
            "{kind}: slip out only after {} s",
            first_out.time_s - jump
        );
        // ... and the ABS must bring it back inside within 0.5 s of the jump.
        let t = series
            .iter()
            .find(|x| x.time_s > first_out.time_s && x.slip_front > -ice_limit)
            .map(|x| x.time_s - jump)
            .unwrap_or_else(|| panic!("{kind}: slip never came back inside the limit"));
        assert!(
            t < 0.5,
            "{kind}: front slip back inside −{ice_limit} after {t} s (worst {worst})"
        );
        assert_eq!(out.summary.wheel_lock_s, 0.0, "{kind}");
        assert!(out.summary.stop.as_ref().unwrap().stopped);
    }
}

/// The optional deceleration-holding test driver is named in the summary and does what it says
/// (it presses harder for `parallel` until z·g), so nobody mistakes it for the SPEC stop.
#[test]
fn hold_deceleration_test_driver_is_named_and_changes_the_parallel_stop() {
    let car = VehicleConfig::default();
    let settings = SimSettings::default();
    let spec = StopSpec {
        hold_deceleration: true,
        ..StopSpec::default()
    };
    let mut s = StrategyKind::Parallel.build(&VehicleModel::new(&car, Road::Dry).unwrap());
    let held = run_stop(&car, &spec, s.as_mut(), &settings).unwrap();
    let m = held.summary.stop.as_ref().unwrap();
    assert_eq!(m.demand, "hold_deceleration_test_driver");
    assert!((m.mfdd_mps2 - 0.8 * G).abs() < 0.03 * 0.8 * G, "MFDD {}", m.mfdd_mps2);
    let open = stop(Road::Dry, StrategyKind::Parallel);
    assert!(open.summary.stop.unwrap().mfdd_mps2 < 0.9 * m.mfdd_mps2);
}

/// Braking quality against the first-order lag's own arithmetic. With friction alone the
/// delivered torque is the demand through the hydraulic lag τ_h (front and rear from one
/// pressure, so T_ach = T_f1/β), and for y′ = (u − y)/τ from rest to a held u∞ the area
/// between input and output is ∫(u − y) dt = τ·(y∞ − y₀) = τ·u∞ whatever the input's path:
/// the tracking error of the whole stop is τ_h·z·m·g·R_t (within 1 %: the 1 ms step's
/// exact discretisation and the last 0.5 m/s). The deepest dip is at the end of the ramp: the
/// demand is the 0.3 s ramp sampled at each 10 ms period's start, through the lag's exact
/// discretisation y ← y + (u − y)·(1 − e^(−Δt/τ)) every 1 ms (computed here); for a smooth
/// ramp of slope k it would be k·τ·(1 − e^(−T_r/τ)), and the staircase adds at most one
/// period's step k·Δt_c. A first-order lag of a rising or held input never runs ahead of it,
/// so all of the error is shortfall.
#[test]
fn friction_only_tracking_error_is_the_hydraulic_lag_times_the_demand() {
    let car = VehicleConfig::default();
    let out = stop(Road::Dry, StrategyKind::Friction);
    let q = out.summary.braking_quality;
    let spec = StopSpec::default();
    let t_total = spec.intensity * car.body.mass_kg * G * car.wheels.tire_radius_m;
    let tau = car.brakes.time_constant_s;
    let area = tau * t_total;
    assert!(
        (q.torque_tracking_error_nms - area).abs() < 0.01 * area,
        "∫|T_total − T_ach| dt = {} N·m·s against τ_h·T_total = {area}",
        q.torque_tracking_error_nms
    );
    // The staircase through the discrete lag, to the end of the ramp and a little after.
    let (dt, dt_c, ramp) = (1e-3, 1e-2, spec.ramp_s);
    let alpha = 1.0 - (-dt / tau).exp();
    let (mut y, mut worst) = (0.0f64, 0.0f64);
    for k in 0..600 {
        let period_start = ((k as f64 * dt + 1e-9) / dt_c).floor() * dt_c;
        let u = t_total * (period_start / ramp).min(1.0);
        y += (u - y) * alpha;
        worst = worst.max(u - y);
    }
    assert!(
        (q.deepest_dip_nm - worst).abs() < 0.01 * worst,
        "deepest dip {} N·m against {worst}",
        q.deepest_dip_nm
    );
    let slope = t_total / ramp;
    let smooth = slope * tau * (1.0 - (-ramp / tau).exp());
    assert!(worst > smooth && worst < smooth + slope * dt_c, "{worst} vs {smooth}");
    let p = Plant::new(&car, Road::Dry).unwrap();
    let m_eff = p.effective_mass_kg();
    assert!((q.deepest_dip_mps2 - q.deepest_dip_nm / (car.wheels.tire_radius_m * m_eff)).abs() < 1e-9);
    assert_eq!((q.motor_at_bound_s, q.charge_limit_s, q.abs_active_s), (0.0, 0.0, 0.0));
    assert!(
        (q.torque_shortfall_nms - q.torque_tracking_error_nms).abs() < 1e-9 * area,
        "{q:?}"
    );
}
