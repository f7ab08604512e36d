//! Traction battery: pack-level R_int model (SPEC §3).
//!
//! Terminal power P = (OCV(SOC) − I·R_int)·I, I > 0 discharges; dSOC/dt = −I/Q.
//! Charge limit I_max(SOC, temperature) from a table, and a pack voltage limit V_max.

use crate::config::BatteryConfig;

/// SOC below which the BMS tapers the discharge limit to zero (empty cut-off), fraction.
pub const EMPTY_CUTOFF_SOC: f64 = 0.02;

pub use crate::table::interp;

/// The pack model.
#[derive(Debug, Clone)]
pub struct Battery {
    cfg: BatteryConfig,
    /// Charge-limit row (fraction per SOC breakpoint) interpolated at the configured temperature.
    charge_fraction_at_temp: Vec<f64>,
}

impl Battery {
    /// Builds the pack from a validated config.
    pub fn new(cfg: &BatteryConfig) -> Self {
        let temps = &cfg.charge_limit_temperature_c;
        let rows = &cfg.charge_limit_fraction;
        let fractions = (0..cfg.charge_limit_soc.len())
            .map(|k| {
                if temps.len() == 1 {
                    rows[0][k]
                } else {
                    let col: Vec<f64> = rows.iter().map(|r| r[k]).collect();
                    interp(temps, &col, cfg.temperature_c)
                }
            })
            .collect();
        Self {
            cfg: cfg.clone(),
            charge_fraction_at_temp: fractions,
        }
    }

    /// Capacity, C (A·s).
    pub fn capacity_c(&self) -> f64 {
        self.cfg.capacity_ah * 3600.0
    }

    /// Internal resistance, Ω.
    pub fn resistance_ohm(&self) -> f64 {
        self.cfg.internal_resistance_ohm
    }

    /// Pack open-circuit voltage at `soc`, V.
    pub fn ocv(&self, soc: f64) -> f64 {
        self.cfg.cells_in_series as f64 * interp(&self.cfg.ocv_soc, &self.cfg.ocv_cell_v, soc)
    }

    /// Pack voltage limit V_max, V.
    pub fn max_voltage(&self) -> f64 {
        self.cfg.cells_in_series as f64 * self.cfg.max_cell_voltage_v
    }

    /// Charge-current limit from the SOC/temperature table alone, A (≥ 0).
    pub fn table_charge_limit(&self, soc: f64) -> f64 {
        self.cfg.max_charge_current_a * interp(&self.cfg.charge_limit_soc, &self.charge_fraction_at_temp, soc)
    }

    /// Effective charge-current limit I_max, A (≥ 0): the table and V_max, i.e.
    /// OCV + I·R_int ≤ V_max ⇒ I ≤ (V_max − OCV)/R_int.
    pub fn max_charge_current(&self, soc: f64) -> f64 {
        self.max_charge_current_at(soc, self.ocv(soc))
    }

    /// [`Battery::max_charge_current`] with the OCV at `soc` already known, A.
    pub fn max_charge_current_at(&self, soc: f64, ocv: f64) -> f64 {
        let table = self.table_charge_limit(soc);
        let r = self.cfg.internal_resistance_ohm;
        if r <= 0.0 {
            return table;
        }
        let headroom = ((self.max_voltage() - ocv) / r).max(0.0);
        table.min(headroom)
    }

    /// Largest charging power magnitude at the terminals, W: (OCV + I_max·R)·I_max.
    pub fn max_charge_power(&self, soc: f64) -> f64 {
        self.max_charge_power_at(soc, self.ocv(soc))
    }

    /// [`Battery::max_charge_power`] with the OCV at `soc` already known, W.
    pub fn max_charge_power_at(&self, soc: f64, ocv: f64) -> f64 {
        let i = self.max_charge_current_at(soc, ocv);
        (ocv + i * self.cfg.internal_resistance_ohm) * i
    }

    /// Discharge-current limit at `soc`, A: the configured limit, tapered linearly to zero over
    /// the last [`EMPTY_CUTOFF_SOC`] of charge (the BMS's empty cut-off).
    pub fn max_discharge_current(&self, soc: f64) -> f64 {
        self.cfg.max_discharge_current_a * (soc / EMPTY_CUTOFF_SOC).clamp(0.0, 1.0)
    }

    /// Largest discharge power at the terminals, W: (OCV − I_d·R)·I_d at the discharge limit
    /// (or at the matched-load maximum OCV/(2R) if that is lower); 0 when empty.
    pub fn max_discharge_power(&self, soc: f64) -> f64 {
        self.max_discharge_power_at(soc, self.ocv(soc))
    }

    /// [`Battery::max_discharge_power`] at a known open-circuit voltage `ocv`, W.
    pub fn max_discharge_power_at(&self, soc: f64, ocv: f64) -> f64 {
        let r = self.cfg.internal_resistance_ohm;
        let mut i = self.max_discharge_current(soc);
        if r > 0.0 {
            i = i.min(ocv / (2.0 * r));
        }
        (ocv - i * r) * i
    }

    /// Current for terminal power `p_w` (> 0 discharging), A, from P = (OCV − I·R)·I:
    /// I = 2P / (OCV + √(OCV² − 4·R·P)), the root that is continuous through P = 0.
    /// Powers beyond the matched-load maximum OCV²/(4R) are clamped to it.
    pub fn current(&self, p_w: f64, soc: f64) -> f64 {
        self.current_at(p_w, self.ocv(soc))
    }

    /// [`Battery::current`] at a known open-circuit voltage `ocv`, A.
    pub fn current_at(&self, p_w: f64, ocv: f64) -> f64 {
        let r = self.cfg.internal_resistance_ohm;
        let disc = (ocv * ocv - 4.0 * r * p_w).max(0.0);
        2.0 * p_w / (ocv + disc.sqrt())
    }

    /// Terminal voltage at current `i_a`, V: OCV − I·R.
    pub fn terminal_voltage(&self, i_a: f64, soc: f64) -> f64 {
        self.ocv(soc) - i_a * self.cfg.internal_resistance_ohm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pack() -> Battery {
        Battery::new(&BatteryConfig::default())
    }

    #[test]
    fn terminal_voltage_for_a_given_current_by_hand() {
        let b = pack();
        // SOC 0.45 is a breakpoint: OCV = 96 × 3.69 = 354.24 V. At 100 A discharge:
        // V = 354.24 − 100 × 0.1 = 344.24 V; at −150 A (charging): 369.24 V.
        assert!((b.ocv(0.45) - 354.24).abs() < 1e-9);
        assert!((b.terminal_voltage(100.0, 0.45) - 344.24).abs() < 1e-9);
        assert!((b.terminal_voltage(-150.0, 0.45) - 369.24).abs() < 1e-9);
        // And the current for the power that gives: P = 344.24 × 100 = 34 424 W.
        assert!((b.current(34424.0, 0.45) - 100.0).abs() < 1e-9);
        assert!((b.current(-369.24 * 150.0, 0.45) + 150.0).abs() < 1e-9);
        assert_eq!(b.current(0.0, 0.45), 0.0);
    }

    #[test]
    fn ocv_interpolates_between_breakpoints() {
        // SOC 0.8 between 0.45 (3.69 V) and 0.84 (4.07 V): 3.69 + 0.35/0.39 × 0.38 = 4.0310 V.
        let b = pack();
        assert!((b.ocv(0.8) / 96.0 - (3.69 + 0.35 / 0.39 * 0.38)).abs() < 1e-12);
        assert_eq!(b.ocv(-0.1), 96.0 * 2.5);
    }

    #[test]
    fn charge_limit_tapers_and_halves_when_cold() {
        let mut cfg = BatteryConfig::default();
        let b = Battery::new(&cfg);
        assert!((b.table_charge_limit(0.3) - 360.0).abs() < 1e-9);
        assert!((b.table_charge_limit(0.8) - 0.68 * 360.0).abs() < 1e-9);
        assert!((b.table_charge_limit(0.95) - 0.18 * 360.0).abs() < 1e-9);
        assert_eq!(b.table_charge_limit(1.0), 0.0);
        // V_max binds at SOC 0.8: (403.2 − 386.98) / 0.1 = 162.2 A < 244.8 A.
        let headroom = (96.0 * 4.2 - b.ocv(0.8)) / 0.1;
        assert!((b.max_charge_current(0.8) - headroom).abs() < 1e-9);
        assert!((headroom - 162.2).abs() < 0.1, "{headroom}");
        cfg.temperature_c = 10.0;
        let cold = Battery::new(&cfg);
        assert!((cold.table_charge_limit(0.3) - 180.0).abs() < 1e-9);
        cfg.temperature_c = 17.5; // halfway between the rows
        let mid = Battery::new(&cfg);
        assert!((mid.table_charge_limit(0.3) - 270.0).abs() < 1e-9);
        // Below 10 °C: a fifth of the 25 °C limit at 0 °C, a tenth at −5 °C, none at −10 °C and
        // colder (the last row is held).
        for (t, want) in [(0.0, 72.0), (-5.0, 36.0), (-10.0, 0.0), (-30.0, 0.0)] {
            cfg.temperature_c = t;
            let b = Battery::new(&cfg);
            assert!(
                (b.table_charge_limit(0.3) - want).abs() < 1e-9,
                "{t} °C: {}",
                b.table_charge_limit(0.3)
            );
        }
        cfg.temperature_c = 0.0;
        assert!((Battery::new(&cfg).table_charge_limit(0.8) - 0.136 * 360.0).abs() < 1e-9);
    }

    #[test]
    fn discharge_limit_tapers_to_zero_at_empty() {
        let b = pack();
        assert_eq!(b.max_discharge_current(0.5), 540.0);
        assert!((b.max_discharge_current(0.01) - 270.0).abs() < 1e-9);
        assert_eq!(b.max_discharge_current(0.0), 0.0);
        assert_eq!(b.max_discharge_power(0.0), 0.0);
    }

    /// Capacity in coulombs and the largest discharge power by hand: 180 A·h = 648 000 C; at
    /// SOC 0.45 (OCV 354.24 V) the 540 A limit gives (354.24 − 540·0.1)·540 = 162 129.6 W; with
    /// R = 1 Ω the matched load OCV/(2R) = 177.12 A is below the limit and the power is
    /// OCV²/(4R) = 31 370.5 W; with R = 0 it is OCV·I.
    #[test]
    fn capacity_and_discharge_power_by_hand() {
        let b = pack();
        assert_eq!(b.capacity_c(), 648_000.0);
        assert!(
            (b.max_discharge_power(0.45) - 162_129.6).abs() < 1e-6,
            "{}",
            b.max_discharge_power(0.45)
        );
        let mut cfg = BatteryConfig {
            internal_resistance_ohm: 1.0,
            ..BatteryConfig::default()
        };
        let p = Battery::new(&cfg).max_discharge_power(0.45);
        assert!((p - 354.24f64.powi(2) / 4.0).abs() < 1e-6, "{p}");
        cfg.internal_resistance_ohm = 0.0;
        let p = Battery::new(&cfg).max_discharge_power(0.45);
        assert!((p - 354.24 * 540.0).abs() < 1e-6, "{p}");
    }

    #[test]
    fn max_charge_power_is_voltage_times_current() {
        let b = pack();
        let i = b.max_charge_current(0.5);
        let p = b.max_charge_power(0.5);
        assert!((b.current(-p, 0.5) + i).abs() < 1e-9);
    }
}
