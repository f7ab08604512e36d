//! `friction`: no regeneration, a conventional car. T_f1 = β·T_total (eq. 11 with T_m = 0).

use super::{BrakeCommand, RegenLimits, Strategy, StrategyInput};
use crate::plant::Plant;

/// Friction-only braking.
#[derive(Debug, Clone)]
pub struct Friction {
    limits: RegenLimits,
}

impl Friction {
    pub fn new(plant: &Plant) -> Self {
        Self {
            limits: RegenLimits::new(plant),
        }
    }
}

impl Strategy for Friction {
    fn name(&self) -> &'static str {
        "friction"
    }

    fn command(&mut self, input: &StrategyInput) -> BrakeCommand {
        BrakeCommand {
            motor_torque_nm: 0.0,
            friction_front_nm: self.limits.friction_front(input.demand_nm, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::test_support::{input, plant};

    #[test]
    fn all_demand_goes_to_friction_split_by_beta() {
        let p = plant();
        let c = Friction::new(&p).command(&input(&p, 15.0, 1000.0));
        assert_eq!(c.motor_torque_nm, 0.0);
        assert!((c.friction_front_nm - 700.0).abs() < 1e-12);
    }
}
