//! Explore readings of the paper's AUKF on a scenario:
//! `cargo run --release -p wmr-scenario --example variants -- paper-line`.

use wmr_scenario::{Estimator, Metrics, Scenario, ScenarioError, simulate};

/// Mean slip errors, final error and collision of three seeds.
fn seeds(sc: &Scenario, kind: Estimator) -> Result<String, ScenarioError> {
    let mut line = String::new();
    for seed in 0..3 {
        let m = Metrics::of(sc, &simulate(sc, kind, seed)?);
        line += &format!(
            " [iL {:.4} iR {:.4} d {:.4} fin {:.2} coll {}]",
            m.i_l.vs_nominal.mean_abs,
            m.i_r.vs_nominal.mean_abs,
            m.delta.vs_nominal.mean_abs,
            m.final_position_error,
            u8::from(m.collided)
        );
    }
    Ok(line)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-line".into());
    let base = Scenario::load(&name)?;
    for signal in ["residual", "innovation"] {
        for target in ["both", "q", "r"] {
            for q_structure in ["full", "diagonal"] {
                let mut sc = base.clone();
                sc.estimator.adaptive.signal = serde_json::from_str(&format!("\"{signal}\""))?;
                sc.estimator.adaptive.target = serde_json::from_str(&format!("\"{target}\""))?;
                sc.estimator.adaptive.q_structure =
                    serde_json::from_str(&format!("\"{q_structure}\""))?;
                println!(
                    "{signal:10} {target:4} {q_structure:8}:{}",
                    seeds(&sc, Estimator::Aukf)?
                );
            }
        }
    }
    println!(
        "ukf                         :{}",
        seeds(&base, Estimator::Ukf)?
    );
    Ok(())
}
