use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::optimizer::*;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::strategy::{BrakeCommand, Strategy, StrategyInput};

struct Spy {
    inner: Nmpc,
    shown: usize,
}
impl Strategy for Spy {
    fn name(&self) -> &'static str {
        "spy"
    }
    fn command(&mut self, input: &StrategyInput) -> BrakeCommand {
        let c = self.inner.command(input);
        if let Some(r) = self.inner.last_report() {
            if !r.status.is_success() && self.shown < 4 {
                self.shown += 1;
                let (p, g) = self.inner.last_instance().unwrap();
                println!("{:?}\n{:?}\n{:?}", r, p, g);
                let ocp = self.inner.ocp().clone();
                let mut solver = Solver::new(ocp.horizon);
                let mut u = g.to_vec();
                let r2 = solver.solve(
                    &ocp,
                    p,
                    &mut u,
                    &SolverOptions {
                        kind: SolverKind::ProjectedNewton,
                        hessian: HessianKind::Auto,
                        max_iterations: 200,
                        time_budget_us: 1e9,
                        tolerance: 1e-6,
                    },
                );
                println!("rerun 200: {:?}\n u {:?}", r2, u);
            }
        }
        c
    }
    fn stats(&self) -> Option<serde_json::Value> {
        self.inner.stats()
    }
}

#[test]
fn wu() {
    let cfg = VehicleConfig::default();
    let cyc = Cycle::embedded("wltc3b").unwrap();
    let plant = Plant::new(&cfg, Road::Dry).unwrap();
    let sim = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let s = NmpcSettings {
        weights: Weights {
            w_u: 0.1,
            ..Weights::default()
        },
        ..NmpcSettings::default()
    };
    let mut spy = Spy {
        inner: Nmpc::new(&plant, s).unwrap(),
        shown: 0,
    };
    let o = run_cycle(&cfg, &cyc, &mut spy, &sim).unwrap().summary;
    println!("{}", o.controller.unwrap()["status_counts"]);
}
