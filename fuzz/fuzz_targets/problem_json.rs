//! `optimizer::problem_file::solve_str` on any text must return a solution or an error, never
//! panic; a solution must have a status and a finite plan inside the torque box
//! T_min ≤ T_m ≤ 0. Inputs whose `vehicle` names a file are skipped: the target must not read
//! arbitrary paths (`/dev/stdin` would block), and vehicle files have their own target
//! (`vehicle_toml`).
#![no_main]

use brakeblend::optimizer::problem_file::solve_str;
use libfuzzer_sys::fuzz_target;
use serde_json::Value;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(Value::Object(o)) = serde_json::from_str::<Value>(&text) {
        if let Some(Value::String(v)) = o.get("vehicle") {
            if !v.trim().eq_ignore_ascii_case("default") {
                return;
            }
        }
    }
    let Ok(out) = solve_str(&text, "fuzz.json") else {
        return;
    };
    assert!(!out.status.is_empty(), "no status: {out:?}");
    let lo = out.bounds.motor_torque_min_nm;
    assert!(lo.is_finite() && lo <= 0.0, "lower bound {lo}");
    for &t in &out.motor_torque_nm {
        let tol = 1e-9 * lo.abs().max(1.0);
        assert!(t >= lo - tol && t <= 0.0, "T_m = {t} outside [{lo}, 0]: {out:?}");
    }
});
