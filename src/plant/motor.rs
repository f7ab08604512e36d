//! Traction motor (SPEC §3, paper eq. 12–13): torque envelope, loss map and torque lag.
//!
//! Sign convention (SPEC §2): T_m < 0 generates (brakes), T_m > 0 drives. Electrical power
//! at the battery terminals P_e = T_m·ω_m + Loss(T_m, ω_m), W, so P_e < 0 charges.

use crate::config::MotorConfig;
use crate::error::{Error, Result};
use crate::table;
use crate::units::rpm_to_radps;

/// Motor loss as a 2-D table over torque (N·m) and speed (rad/s), W, bilinear between
/// points and clamped to the table's edges outside it.
#[derive(Debug, Clone, PartialEq)]
pub struct LossMap {
    torque_nm: Vec<f64>,
    speed_radps: Vec<f64>,
    /// Row-major `[torque][speed]`, W, every value ≥ 0.
    loss_w: Vec<f64>,
    /// Spacing of each axis when it is uniform ([`table::uniform_step`]): O(1) lookup.
    uniform: [Option<f64>; 2],
}

impl LossMap {
    /// Builds a table from axes and row-major values, checking shape and values.
    pub fn new(torque_nm: Vec<f64>, speed_radps: Vec<f64>, loss_w: Vec<f64>, file: &str) -> Result<Self> {
        crate::config::check_axis(file, "loss map torque axis", &torque_nm)?;
        crate::config::check_axis(file, "loss map speed axis", &speed_radps)?;
        if loss_w.len() != torque_nm.len() * speed_radps.len() {
            return Err(Error::invalid(file, "loss map", "table size does not match its axes"));
        }
        if let Some(bad) = loss_w.iter().find(|l| !l.is_finite() || **l < 0.0) {
            return Err(Error::invalid(
                file,
                "loss map",
                format!("loss {bad} W: must be finite and >= 0"),
            ));
        }
        let uniform = [table::uniform_step(&torque_nm), table::uniform_step(&speed_radps)];
        Ok(Self {
            torque_nm,
            speed_radps,
            loss_w,
            uniform,
        })
    }

    /// The default table from the parametric model Loss = k_c·T² + k_i·ω + k_w·ω³ + C₀
    /// (SPEC §3), on a uniform grid from −regen peak to +peak torque and 0 to top speed.
    pub fn parametric(m: &MotorConfig) -> Self {
        let nt = m.loss_map_torque_points.max(2);
        let nw = m.loss_map_speed_points.max(2);
        let t_lo = -m.regen_peak_torque_nm.max(1.0);
        let t_hi = m.peak_torque_nm;
        let w_hi = rpm_to_radps(m.max_speed_rpm);
        let torque: Vec<f64> = (0..nt)
            .map(|i| t_lo + (t_hi - t_lo) * i as f64 / (nt - 1) as f64)
            .collect();
        let speed: Vec<f64> = (0..nw).map(|j| w_hi * j as f64 / (nw - 1) as f64).collect();
        let mut loss = Vec::with_capacity(nt * nw);
        for &t in &torque {
            for &w in &speed {
                loss.push(parametric_loss(m, t, w));
            }
        }
        let uniform = [table::uniform_step(&torque), table::uniform_step(&speed)];
        Self {
            torque_nm: torque,
            speed_radps: speed,
            loss_w: loss,
            uniform,
        }
    }

    /// Reads a bench map CSV: first row `torque_nm\speed_rpm` (any label) then the speeds in
    /// rpm; each further row a torque in N·m then the losses in W at those speeds.
    pub fn from_csv_str(text: &str, file: &str) -> Result<Self> {
        let mut rows = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim().trim_start_matches('\u{feff}');
            if line.is_empty() {
                continue;
            }
            rows.push((i + 1, line));
        }
        let Some(&(hline, header)) = rows.first() else {
            return Err(Error::Csv {
                file: file.into(),
                line: 1,
                message: "empty loss map: expected a header row of speeds in rpm".into(),
            });
        };
        let num = |line: usize, cell: &str, what: &str| -> Result<f64> {
            let v: f64 = cell.trim().parse().map_err(|_| Error::Csv {
                file: file.into(),
                line,
                message: format!("{what}: `{}` is not a number", cell.trim()),
            })?;
            if !v.is_finite() {
                return Err(Error::Csv {
                    file: file.into(),
                    line,
                    message: format!("{what}: {v} is not finite"),
                });
            }
            Ok(v)
        };
        let hcells: Vec<&str> = header.split(',').collect();
        if hcells.len() < 3 {
            return Err(Error::Csv {
                file: file.into(),
                line: hline,
                message: "the header needs a label and at least 2 speeds (rpm)".into(),
            });
        }
        let mut speed = Vec::new();
        for (j, c) in hcells[1..].iter().enumerate() {
            speed.push(rpm_to_radps(num(hline, c, &format!("speed column {}", j + 1))?));
        }
        let mut torque = Vec::new();
        let mut loss = Vec::new();
        for &(line, row) in &rows[1..] {
            let cells: Vec<&str> = row.split(',').collect();
            if cells.len() != hcells.len() {
                return Err(Error::Csv {
                    file: file.into(),
                    line,
                    message: format!("{} cells, the header has {}", cells.len(), hcells.len()),
                });
            }
            let t = num(line, cells[0], "torque_nm")?;
            if let Some(&prev) = torque.last() {
                if t <= prev {
                    return Err(Error::Csv {
                        file: file.into(),
                        line,
                        message: format!("torque_nm {t} after {prev}: torques must increase"),
                    });
                }
            }
            torque.push(t);
            for (j, c) in cells[1..].iter().enumerate() {
                let l = num(line, c, &format!("loss_w at speed column {}", j + 1))?;
                if l < 0.0 {
                    return Err(Error::Csv {
                        file: file.into(),
                        line,
                        message: format!("loss_w at speed column {}: {l} W is negative", j + 1),
                    });
                }
                loss.push(l);
            }
        }
        if torque.len() < 2 {
            return Err(Error::Csv {
                file: file.into(),
                line: rows.last().map_or(1, |r| r.0),
                message: "the loss map needs at least 2 torque rows".into(),
            });
        }
        Self::new(torque, speed, loss, file)
    }

    /// Reads a bench map CSV file (see [`LossMap::from_csv_str`]).
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = crate::input::read_text(path)?;
        Self::from_csv_str(&text, &path.display().to_string())
    }

    /// Loss at (T, ω), W; ω is taken as |ω|.
    pub fn loss(&self, torque_nm: f64, speed_radps: f64) -> f64 {
        self.loss_and_slopes(torque_nm, speed_radps).0
    }

    /// Loss and its partial derivatives (∂/∂T in W/(N·m), ∂/∂ω in W/(rad/s)) of the
    /// bilinear interpolant: one-sided at cell edges (the cell above an inner node), the
    /// inside cell's slope on the table's edge nodes themselves, zero strictly outside. At the
    /// edge nodes the loss has a kink; the inside slope is the one a feasible direction sees:
    /// the generated table's torque axis runs from −T_reg to T_peak, and the safeguarded Newton
    /// of [`Motor::regen_torque_for_power`] takes its first step from −T_reg, into the table.
    /// (The NMPC uses its own smooth interpolant, `optimizer::model::SmoothLoss`.)
    pub fn loss_and_slopes(&self, torque_nm: f64, speed_radps: f64) -> (f64, f64, f64) {
        let w = speed_radps.abs();
        let (i, ft) = table::cell(&self.torque_nm, self.uniform[0], torque_nm);
        let (j, fw) = table::cell(&self.speed_radps, self.uniform[1], w);
        let nw = self.speed_radps.len();
        let l00 = self.loss_w[i * nw + j];
        let l01 = self.loss_w[i * nw + j + 1];
        let l10 = self.loss_w[(i + 1) * nw + j];
        let l11 = self.loss_w[(i + 1) * nw + j + 1];
        let lo = l00 + (l01 - l00) * fw;
        let hi = l10 + (l11 - l10) * fw;
        let loss = lo + (hi - lo) * ft;
        let inside_t = torque_nm >= self.torque_nm[0] && torque_nm <= self.torque_nm[self.torque_nm.len() - 1];
        let inside_w = w >= self.speed_radps[0] && w <= self.speed_radps[nw - 1];
        let dt = if inside_t {
            (hi - lo) / (self.torque_nm[i + 1] - self.torque_nm[i])
        } else {
            0.0
        };
        let dw = if inside_w {
            ((l01 - l00) * (1.0 - ft) + (l11 - l10) * ft) / (self.speed_radps[j + 1] - self.speed_radps[j])
        } else {
            0.0
        };
        (loss, dt, dw)
    }

    /// Torque axis, N·m.
    pub fn torque_axis(&self) -> &[f64] {
        &self.torque_nm
    }
    /// Speed axis, rad/s.
    pub fn speed_axis(&self) -> &[f64] {
        &self.speed_radps
    }
}

/// Parametric loss k_c·T² + k_i·|ω| + k_w·|ω|³ + C₀, W (SPEC §3).
pub fn parametric_loss(m: &MotorConfig, torque_nm: f64, speed_radps: f64) -> f64 {
    let w = speed_radps.abs();
    m.loss_copper_w_per_nm2 * torque_nm * torque_nm
        + m.loss_iron_w_per_radps * w
        + m.loss_windage_w_per_radps3 * w * w * w
        + m.loss_constant_w
}

/// The motor: envelope and loss map.
#[derive(Debug, Clone)]
pub struct Motor {
    /// Peak driving torque T_peak, N·m (> 0).
    pub peak_torque_nm: f64,
    /// Peak driving power P_peak, W (> 0).
    pub peak_power_w: f64,
    /// Peak regenerative torque magnitude, N·m (> 0; eq. 26's T_min at low speed is −this).
    pub regen_peak_torque_nm: f64,
    /// Peak regenerative power magnitude, W (> 0).
    pub regen_peak_power_w: f64,
    /// First-order lag τ_m of the actual torque behind its command, s (SPEC §3).
    pub time_constant_s: f64,
    /// Loss map Loss(T_m, ω_m) ≥ 0, W (bench table or the parametric default).
    pub map: LossMap,
}

impl Motor {
    /// Builds the motor; loads the bench map if the config names one.
    pub fn new(m: &MotorConfig) -> Result<Self> {
        let map = if m.loss_map_csv.is_empty() {
            LossMap::parametric(m)
        } else {
            LossMap::from_file(std::path::Path::new(&m.loss_map_csv))?
        };
        Ok(Self {
            peak_torque_nm: m.peak_torque_nm,
            peak_power_w: m.peak_power_w,
            regen_peak_torque_nm: m.regen_peak_torque_nm,
            regen_peak_power_w: m.regen_peak_power_w,
            time_constant_s: m.time_constant_s,
            map,
        })
    }

    /// Largest driving torque at motor speed ω_m: min(T_peak, P_peak/ω_m), N·m.
    pub fn max_drive_torque(&self, speed_radps: f64) -> f64 {
        let w = speed_radps.abs();
        if w * self.peak_torque_nm <= self.peak_power_w {
            self.peak_torque_nm
        } else {
            self.peak_power_w / w
        }
    }

    /// Largest regenerative torque *magnitude* at ω_m: min(T_reg, P_reg/ω_m), N·m
    /// (eq. 26's T_min = −this).
    pub fn max_regen_torque(&self, speed_radps: f64) -> f64 {
        let w = speed_radps.abs();
        if w * self.regen_peak_torque_nm <= self.regen_peak_power_w {
            self.regen_peak_torque_nm
        } else {
            self.regen_peak_power_w / w
        }
    }

    /// Electrical power P_e = T_m·ω_m + Loss(T_m, ω_m), W; negative charges (SPEC §3).
    pub fn electrical_power(&self, torque_nm: f64, speed_radps: f64) -> f64 {
        torque_nm * speed_radps + self.map.loss(torque_nm, speed_radps)
    }

    /// Largest regenerative torque magnitude the motor may brake with, N·m ≥ 0, at motor speed
    /// `speed_radps` under the BMS charge-power limit `charge_power_w` ≥ 0 at the terminals:
    /// min(T_env(ω_m) (eq. 26), the |T_m| whose P_e = −P_chg (eq. 28)). The one regen bound
    /// of the crate: the plant's torque limit, the ECU's hard limit, the supervisor's motor
    /// model and the NMPC's box all come from it.
    ///
    /// `wanted_nm` ≥ 0 is the magnitude the caller would apply: the battery limit is solved
    /// for only when that magnitude would exceed it (a root search per call otherwise), so the
    /// result is exact wherever it binds (≤ `wanted_nm`) and may be the envelope where it does
    /// not. Pass `f64::INFINITY` for the bound itself. Non-finite speeds give the peak torque.
    pub fn regen_torque_limit(&self, speed_radps: f64, charge_power_w: f64, wanted_nm: f64) -> f64 {
        if !speed_radps.is_finite() {
            return self.regen_peak_torque_nm;
        }
        let env = self.max_regen_torque(speed_radps);
        let probe = wanted_nm.min(env);
        if probe.is_nan() || probe <= 0.0 {
            return env;
        }
        let p_min = -charge_power_w.max(0.0);
        if self.electrical_power(-probe, speed_radps) < p_min {
            (-self.regen_torque_for_power(probe, speed_radps, p_min)).clamp(0.0, env)
        } else {
            env
        }
    }

    /// The battery-limited bound of [`Motor::regen_torque_limit`]`(speed, charge power,
    /// ∞)` where it is below `wanted_nm`, else the envelope: so min(`wanted_nm`, this) is
    /// min(`wanted_nm`, the bound) to the last bit, and the root search runs only when the
    /// wish reaches the battery limit (not on every call, as with ∞). The search starts from
    /// the envelope, as the bound's own does. For callers that take the lesser of a wish and
    /// the bound (the strategies, the ECU, the supervisor): measured in docs/performance.md.
    pub fn regen_torque_bound_for(&self, speed_radps: f64, charge_power_w: f64, wanted_nm: f64) -> f64 {
        if wanted_nm.is_nan() || wanted_nm < 0.0 || !speed_radps.is_finite() {
            return self.regen_torque_limit(speed_radps, charge_power_w, f64::INFINITY);
        }
        let env = self.max_regen_torque(speed_radps);
        let probe = wanted_nm.min(env);
        let p_min = -charge_power_w.max(0.0);
        if probe > 0.0 && self.electrical_power(-probe, speed_radps) < p_min {
            self.regen_torque_limit(speed_radps, charge_power_w, f64::INFINITY)
        } else {
            env
        }
    }

    /// The regenerative torque (≤ 0) whose electrical power is no lower than `p_min_w`
    /// (< 0, the most the battery accepts), in [−`t_env`, 0]; returns −`t_env` if that already
    /// satisfies the limit. Safeguarded Newton on P_e(T) − p_min, which is piecewise linear in
    /// T for a bilinear table (so it ends in a few steps), with bisection as the fallback.
    pub fn regen_torque_for_power(&self, t_env: f64, speed_radps: f64, p_min_w: f64) -> f64 {
        let w = speed_radps;
        let f = |t: f64| {
            let (loss, dl_dt, _) = self.map.loss_and_slopes(t, w);
            (t * w + loss - p_min_w, w + dl_dt)
        };
        let (f_lo, _) = f(-t_env);
        if f_lo >= 0.0 {
            return -t_env;
        }
        // Bracket [lo, hi] with f(lo) < 0 ≤ f(hi); P_e rises towards T = 0 wherever the limit
        // can bind (|P_e| large ⇒ ω large).
        let (mut lo, mut hi) = (-t_env, 0.0);
        let mut t = -t_env;
        let (mut ft, mut slope) = (f_lo, f(-t_env).1);
        for _ in 0..60 {
            let newton = t - ft / slope;
            t = if slope > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            (ft, slope) = f(t);
            if ft >= 0.0 {
                hi = t;
                if ft <= 1e-9 * p_min_w.abs() {
                    break;
                }
            } else {
                lo = t;
            }
            if hi - lo < 1e-9 {
                break;
            }
        }
        hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motor() -> Motor {
        Motor::new(&MotorConfig::default()).unwrap()
    }

    #[test]
    fn envelope_corner_is_power_over_torque() {
        // 150 kW / 300 N·m → corner at 500 rad/s (4775 rpm).
        let m = motor();
        assert_eq!(m.max_drive_torque(0.0), 300.0);
        assert_eq!(m.max_drive_torque(500.0), 300.0);
        assert!((m.max_drive_torque(1000.0) - 150.0).abs() < 1e-12);
        assert!((m.max_regen_torque(-750.0) - 200.0).abs() < 1e-12);
    }

    #[test]
    fn generated_table_reproduces_the_parametric_model_at_its_nodes_and_between() {
        let cfg = MotorConfig::default();
        let m = motor();
        // Nodes: exact. Torque axis spacing 10 N·m, speed 1256.6/48 rad/s.
        for &t in &[-300.0, -100.0, 0.0, 250.0] {
            for j in [0usize, 7, 48] {
                let w = m.map.speed_axis()[j];
                assert!((m.map.loss(t, w) - parametric_loss(&cfg, t, w)).abs() < 1e-9);
            }
        }
        // Mid-cell: bilinear error of k_c·T² over a 10 N·m cell is k_c·(Δ/2)² = 1.25 W.
        let w = m.map.speed_axis()[10];
        let err = m.map.loss(-95.0, w) - parametric_loss(&cfg, -95.0, w);
        assert!((err - 1.25).abs() < 1e-6, "{err}");
    }

    /// The generated table spans exactly [−regen peak, peak] in torque and [0, top speed] in
    /// speed, with the configured numbers of points.
    #[test]
    fn generated_table_spans_the_motor_envelope() {
        let cfg = MotorConfig::default();
        let m = motor();
        let t = m.map.torque_axis();
        assert_eq!(t.len(), cfg.loss_map_torque_points);
        assert_eq!(t[0], -cfg.regen_peak_torque_nm);
        assert!((t[t.len() - 1] - cfg.peak_torque_nm).abs() < 1e-9);
        let w = m.map.speed_axis();
        assert_eq!(w.len(), cfg.loss_map_speed_points);
        assert_eq!(w[0], 0.0);
        assert!((w[w.len() - 1] - rpm_to_radps(cfg.max_speed_rpm)).abs() < 1e-9);
    }

    /// A bench map may hold losses of exactly 0 W and as few as two torque rows; between its
    /// nodes the loss is bilinear, here on a map that is not a sum of a torque part and a speed
    /// part (loss = T·n/100 at its nodes), in its second speed cell, so that every corner
    /// counts: at (50 N·m, 1500 rpm) ½·(½·(0 + 0) + ½·(1000 + 2000)) = 750 W.
    #[test]
    fn a_two_row_map_with_zero_losses_interpolates_bilinearly() {
        let text = "torque_nm\\speed_rpm,0,1000,2000\n0,0,0,0\n100,0,1000,2000\n";
        let map = LossMap::from_csv_str(text, "map.csv").unwrap();
        assert!((map.loss(50.0, rpm_to_radps(1500.0)) - 750.0).abs() < 1e-9);
        assert!((map.loss(100.0, rpm_to_radps(2000.0)) - 2000.0).abs() < 1e-9);
        assert!((map.loss(25.0, rpm_to_radps(500.0)) - 0.25 * 0.5 * 1000.0).abs() < 1e-9);
    }

    /// Beyond the table the loss holds its edge value, so both slopes there are 0 (above the
    /// peak torque and beyond the top speed, one axis at a time).
    #[test]
    fn beyond_the_table_the_loss_is_flat() {
        let m = motor();
        let (t_max, w_max) = (
            *m.map.torque_axis().last().unwrap(),
            *m.map.speed_axis().last().unwrap(),
        );
        let (edge, _, _) = m.map.loss_and_slopes(t_max, 400.0);
        let (l, dt, dw) = m.map.loss_and_slopes(t_max + 50.0, 400.0);
        assert_eq!((l, dt), (edge, 0.0));
        assert!(dw > 0.0, "inside in speed: {dw}");
        let (edge, _, _) = m.map.loss_and_slopes(-73.0, w_max);
        let (l, dt, dw) = m.map.loss_and_slopes(-73.0, w_max + 100.0);
        assert_eq!((l, dw), (edge, 0.0));
        assert!(
            dt < 0.0,
            "inside in torque (regenerating, loss falls towards 0 N·m): {dt}"
        );
    }

    /// On the table's edge nodes the slope is the inside cell's (one-sided), just outside 0.
    #[test]
    fn on_the_tables_edge_nodes_the_slope_is_the_inside_cells() {
        let m = motor();
        let (ta, wa) = (m.map.torque_axis(), m.map.speed_axis());
        let (t0, t1, tn) = (ta[0], ta[1], ta[ta.len() - 1]);
        let (w0, w1, wn) = (wa[0], wa[1], wa[wa.len() - 1]);
        let w = 0.5 * (wa[3] + wa[4]);
        let t = 0.5 * (ta[3] + ta[4]);
        // The inside cell's slopes, by its two nodes (bilinear: exact along an edge).
        let dt_first = (m.map.loss(t1, w) - m.map.loss(t0, w)) / (t1 - t0);
        let tm = ta[ta.len() - 2];
        let dt_last = (m.map.loss(tn, w) - m.map.loss(tm, w)) / (tn - tm);
        let dw_first = (m.map.loss(t, w1) - m.map.loss(t, w0)) / (w1 - w0);
        let wm = wa[wa.len() - 2];
        let dw_last = (m.map.loss(t, wn) - m.map.loss(t, wm)) / (wn - wm);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        let (_, dt, _) = m.map.loss_and_slopes(t0, w);
        assert!(close(dt, dt_first) && dt != 0.0, "{dt} vs {dt_first}");
        let (_, dt, _) = m.map.loss_and_slopes(tn, w);
        assert!(close(dt, dt_last) && dt != 0.0, "{dt} vs {dt_last}");
        let (_, _, dw) = m.map.loss_and_slopes(t, w0);
        assert!(close(dw, dw_first) && dw != 0.0, "{dw} vs {dw_first}");
        let (_, _, dw) = m.map.loss_and_slopes(t, wn);
        assert!(close(dw, dw_last) && dw != 0.0, "{dw} vs {dw_last}");
        // Strictly outside: flat.
        assert_eq!(m.map.loss_and_slopes(t0 - 1e-6, w).1, 0.0);
        assert_eq!(m.map.loss_and_slopes(tn + 1e-6, w).1, 0.0);
        assert_eq!(m.map.loss_and_slopes(t, wn + 1e-6).2, 0.0);
    }

    #[test]
    fn loss_slopes_match_finite_differences_inside_a_cell() {
        let m = motor();
        let (t, w) = (-73.0, 401.3);
        let (_, dt, dw) = m.map.loss_and_slopes(t, w);
        let h = 1e-4;
        let fdt = (m.map.loss(t + h, w) - m.map.loss(t - h, w)) / (2.0 * h);
        let fdw = (m.map.loss(t, w + h) - m.map.loss(t, w - h)) / (2.0 * h);
        assert!((dt - fdt).abs() < 1e-6 && (dw - fdw).abs() < 1e-6);
    }

    #[test]
    fn electrical_power_hand_value() {
        // T = −100 N·m at 400 rad/s: mech −40 kW; loss = 0.05·1e4 + 2·400 + 5e-7·6.4e7 + 150
        // = 500 + 800 + 32 + 150 = 1482 W (at a node in T; bilinear in ω adds < 1 W).
        let m = motor();
        let p = m.electrical_power(-100.0, 400.0);
        assert!((p - (-40000.0 + 1482.0)).abs() < 1.0, "{p}");
        // Regen costs energy at crawl speed: T = −50 N·m at 5 rad/s.
        assert!(m.electrical_power(-50.0, 5.0) > 0.0);
    }

    /// The safeguarded Newton of `regen_torque_for_power` against a plain bisection on the
    /// same P_e(T) = p_min, on a bench map with a kink that sends the first Newton step far
    /// outside its bracket (at 1000 rpm the loss falls by 104 W per N·m from −300 to −200 N·m,
    /// almost cancelling T·ω there), so that the bisection fallback has to work; and on the
    /// default map at several speeds and limits.
    #[test]
    fn regen_torque_for_power_matches_a_plain_bisection() {
        let bisect = |m: &Motor, t_env: f64, w: f64, p_min: f64| {
            let (mut lo, mut hi) = (-t_env, 0.0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if m.electrical_power(mid, w) < p_min {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hi
        };
        let mut kinked = motor();
        kinked.map = LossMap::from_csv_str(
            "torque_nm\\speed_rpm,0,1000,12000\n-300,0,20000,40000\n-200,0,9600,30000\n0,0,100,1000\n300,0,20000,40000\n",
            "kinked.csv",
        )
        .unwrap();
        let w = rpm_to_radps(1000.0);
        assert!(kinked.electrical_power(-300.0, w) < -10_500.0);
        let t = kinked.regen_torque_for_power(300.0, w, -10_500.0);
        let want = bisect(&kinked, 300.0, w, -10_500.0);
        assert!((t - want).abs() < 1e-6, "{t} vs bisection {want}");
        assert!((kinked.electrical_power(t, w) + 10_500.0).abs() < 1e-3);
        let m = motor();
        for (w, p_min) in [
            (300.0, -20_000.0),
            (500.0, -60_000.0),
            (900.0, -100_000.0),
            (1200.0, -40_000.0),
        ] {
            let t = m.regen_torque_for_power(m.max_regen_torque(w), w, p_min);
            let want = bisect(&m, m.max_regen_torque(w), w, p_min);
            assert!((t - want).abs() < 1e-6, "{w} rad/s, {p_min} W: {t} vs bisection {want}");
        }
    }

    #[test]
    fn regen_torque_for_power_meets_the_limit() {
        let m = motor();
        let t = m.regen_torque_for_power(300.0, 500.0, -60000.0);
        assert!((m.electrical_power(t, 500.0) + 60000.0).abs() < 1.0);
        assert_eq!(m.regen_torque_for_power(50.0, 500.0, -60000.0), -50.0);
    }

    #[test]
    fn csv_map_round_trip_and_errors() {
        let text = "torque_nm\\speed_rpm,0,1000,2000\n-100,600,900,1300\n0,100,300,600\n100,600,900,1300\n";
        let map = LossMap::from_csv_str(text, "map.csv").unwrap();
        assert!(
            (map.loss(-50.0, rpm_to_radps(500.0)) - 0.5 * (0.5 * (600.0 + 900.0) + 0.5 * (100.0 + 300.0))).abs() < 1e-9
        );
        let e = LossMap::from_csv_str("", "map.csv").unwrap_err().to_string();
        assert!(e.contains("map.csv") && e.contains("empty"), "{e}");
        let e = LossMap::from_csv_str("x,0,1000\n-100,1,x\n0,1,2\n", "map.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("not a number"), "{e}");
        let e = LossMap::from_csv_str("x,0,1000\n-100,1,-2\n0,1,2\n", "map.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("negative"), "{e}");
        let e = LossMap::from_csv_str("x,0,1000\n0,1,2\n-100,1,2\n", "map.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("increase"), "{e}");
        let e = LossMap::from_csv_str("x,0,1000\n0,1,2\n", "map.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 2 torque rows"), "{e}");
        let e = LossMap::from_csv_str("x,0,1000\n0,1\n", "map.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("cells"), "{e}");
    }

    /// The programmatic constructor checks what the CSV reader checks: a table whose size
    /// does not match its axes, and a loss that is negative, NaN or infinite, are errors that
    /// name the file and the map; a zero loss is fine.
    #[test]
    fn new_refuses_a_bad_table() {
        let axes = || (vec![-100.0, 0.0], vec![0.0, 100.0]);
        for (loss, says) in [
            (vec![1.0, 2.0, 3.0], "size"),
            (vec![1.0, -2.0, 3.0, 4.0], "-2"),
            (vec![1.0, f64::NAN, 3.0, 4.0], "NaN"),
            (vec![1.0, 2.0, f64::INFINITY, 4.0], "inf"),
        ] {
            let (t, w) = axes();
            match LossMap::new(t, w, loss, "car.toml") {
                Err(Error::Invalid { file, key, message }) => {
                    assert_eq!((file.as_str(), key.as_str()), ("car.toml", "loss map"));
                    assert!(message.contains(says), "{message}");
                }
                other => panic!("{says}: {other:?}"),
            }
        }
        let (t, w) = axes();
        assert_eq!(
            LossMap::new(t, w, vec![0.0; 4], "car.toml").unwrap().loss(-50.0, 50.0),
            0.0
        );
    }
}
