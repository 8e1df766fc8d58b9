//! Print the metrics of every estimator on a scenario:
//! `cargo run --release -p wmr-scenario --example quick -- paper-line [seed]`.

use wmr_scenario::{Estimator, Metrics, Scenario, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-line".into());
    let seed: u64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let sc = Scenario::load(&name)?;
    for kind in Estimator::ALL {
        let t = std::time::Instant::now();
        let log = simulate(&sc, kind, seed)?;
        let el = t.elapsed();
        let m = Metrics::of(&sc, &log);
        println!(
            "{:11} {:6.2} ms | iL max {:.4} mean {:.4} | iR max {:.4} mean {:.4} | d max {:.4} mean {:.4} | min d_ro {:.3} coll {} det {:.2}s | rmse {:.3} final {:.3} sat {:.2}",
            kind.name(),
            el.as_secs_f64() * 1e3,
            m.i_l.vs_nominal.max_abs,
            m.i_l.vs_nominal.mean_abs,
            m.i_r.vs_nominal.max_abs,
            m.i_r.vs_nominal.mean_abs,
            m.delta.vs_nominal.max_abs,
            m.delta.vs_nominal.mean_abs,
            m.min_distance,
            m.collided,
            m.time_in_detection,
            m.tracking_rmse_outside,
            m.final_position_error,
            m.saturation_fraction
        );
    }
    Ok(())
}
