//! The sensor frame: what the brake ECU measures and knows each control period, the whole
//! view a strategy has of the car (issue 9). Built by [`crate::plant::Plant::measure`] (ideal
//! sensors) or [`crate::vehicle_model::VehicleModel::rolling_frame`], corrupted by the fault
//! schedule's sensor faults, or filled from recorded data.

/// What the brake ECU measures and knows each control period: the strategy's whole view of
/// the car. Speeds come from the (possibly faulty) sensors; battery figures from the BMS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFrame {
    /// Time, s.
    pub time_s: f64,
    /// Control period Δt, s.
    pub dt_s: f64,
    /// Vehicle speed estimate v, m/s.
    pub v_mps: f64,
    /// Measured front wheel speed ω₁, rad/s.
    pub omega_front: f64,
    /// Measured rear wheel speed ω₂, rad/s.
    pub omega_rear: f64,
    /// Battery state of charge (BMS estimate), fraction.
    pub soc: f64,
    /// BMS charge-current limit I_max (table and V_max), A ≥ 0.
    pub charge_current_limit_a: f64,
    /// BMS charge-power limit at the terminals, W ≥ 0.
    pub charge_power_limit_w: f64,
    /// Battery open-circuit voltage (BMS), V.
    pub battery_ocv_v: f64,
    /// Battery pack temperature (BMS), °C.
    pub battery_temperature_c: f64,
    /// Measured (actual) motor torque, N·m, < 0 generating.
    pub motor_torque_nm: f64,
    /// Slip limit s_max of the road as the ECU knows it (magnitude), dimensionless.
    pub slip_limit: f64,
    /// Whether the hydraulic unit's ABS is modulating the (front, rear) axle.
    pub abs_active: [bool; 2],
    /// Total braking demand T_total ≥ 0 at the wheels, N·m (0 when not braking).
    pub demand_nm: f64,
    /// CPU time the ECU's scheduler grants the strategy this period, µs (∞: no limit beyond
    /// the strategy's own budget; 0: none, an overrun fault).
    pub compute_budget_us: f64,
}

impl Default for SensorFrame {
    fn default() -> Self {
        Self {
            time_s: 0.0,
            dt_s: 0.0,
            v_mps: 0.0,
            omega_front: 0.0,
            omega_rear: 0.0,
            soc: 0.0,
            charge_current_limit_a: 0.0,
            charge_power_limit_w: 0.0,
            battery_ocv_v: 0.0,
            battery_temperature_c: 25.0,
            motor_torque_nm: 0.0,
            slip_limit: 0.0,
            abs_active: [false; 2],
            demand_nm: 0.0,
            compute_budget_us: f64::INFINITY,
        }
    }
}
