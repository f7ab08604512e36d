//! Writes the committed NMPC problem-file set (issue 11, item 1): `tests/data/problems/`,
//! a designed grid and seeded random instances, each a minimal problem file (docs/nmpc.md §5)
//! that leaves every solver setting at its default, so the set tests the defaults in force.
//!
//! `cargo run --release --example problem_set [DIR]`
//!
//! Grid (`grid_*.json`, 64): road dry/wet/snow/ice × v₀ 2, 5, 12, 25 m/s × front slip 0 or
//! −0.08 (rear half of it) × demand 0.3 or 0.7 g; SOC 0.8, previous torque −50 N·m.
//! Random (`random_*.json`, 100, fixed seed): v₀ 0.6–35 m/s, road uniform, front slip −0.2–0,
//! rear slip a random fraction of it, demand 0–1 g, SOC 0.2–0.95, previous torque −250–0 N·m,
//! and for one in three a charge-current limit of 20–150 A.
//! `tests/nmpc_problem_set.rs` solves every file with the default budget and from several
//! starts.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::units::G;
use serde_json::json;
use std::path::PathBuf;

/// xorshift64*: a fixed-seed generator, so the set is reproducible without a dependency.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    }
}

/// One minimal problem file: front and rear slips `slips`, demand `z` in g.
fn problem(road: Road, v: f64, slips: [f64; 2], z: f64, soc: f64, prev: f64, limit: Option<f64>) -> serde_json::Value {
    let [s1, s2] = slips;
    let car = VehicleConfig::default();
    let r = car.wheels.tire_radius_m;
    let mut p = json!({
        "road": road.to_string(),
        "state": {
            "v_mps": v,
            "omega_front_radps": v * (1.0 + s1) / r,
            "omega_rear_radps": v * (1.0 + s2) / r,
            "motor_torque_prev_nm": prev,
        },
        "demand_nm": z * car.body.mass_kg * G * r,
        "soc": soc,
    });
    if let Some(l) = limit {
        p["charge_current_limit_a"] = json!(l);
    }
    p
}

fn main() -> std::io::Result<()> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("tests/data/problems"));
    std::fs::create_dir_all(&dir)?;
    let roads = [Road::Dry, Road::Wet, Road::Snow, Road::Ice];
    let mut k = 0;
    for road in roads {
        for v in [2.0, 5.0, 12.0, 25.0] {
            for s1 in [0.0, -0.08] {
                for z in [0.3, 0.7] {
                    let p = problem(road, v, [s1, 0.5 * s1], z, 0.8, -50.0, None);
                    let name = format!("grid_{k:03}_{road}_{v}mps_s{}_{z}g.json", -s1);
                    std::fs::write(dir.join(name), serde_json::to_string_pretty(&p)? + "\n")?;
                    k += 1;
                }
            }
        }
    }
    let mut rng = Rng(0x1155_2026_1215_0011);
    for i in 0..100 {
        let road = roads[(rng.uniform(0.0, 4.0) as usize).min(3)];
        let v = rng.uniform(0.6, 35.0);
        let s1 = rng.uniform(-0.2, 0.0);
        let s2 = s1 * rng.uniform(0.0, 1.0);
        let z = rng.uniform(0.0, 1.0);
        let soc = rng.uniform(0.2, 0.95);
        let prev = rng.uniform(-250.0, 0.0);
        let limit = (rng.uniform(0.0, 3.0) < 1.0).then(|| rng.uniform(20.0, 150.0));
        let p = problem(road, v, [s1, s2], z, soc, prev, limit);
        std::fs::write(
            dir.join(format!("random_{i:03}.json")),
            serde_json::to_string_pretty(&p)? + "\n",
        )?;
    }
    println!("wrote {} grid and 100 random problem files to {}", k, dir.display());
    Ok(())
}
