//! Print the golden values of `tests/scenario.rs::value_stability_*`:
//! `cargo run -p wmr-scenario --example golden > crates/wmr-scenario/tests/golden_paper_line_t10.txt`.

use wmr_scenario::{Estimator, Scenario, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sc = Scenario::builtin("paper-line")?;
    let log = simulate(&sc, Estimator::Aukf, 0)?;
    let r = &log.rows[500];
    println!(
        "[{:e}, {:e}, {:e}, {:e}, {:e}, {:e}]",
        r.x, r.y, r.est_i_l, r.est_i_r, r.est_delta, r.omega_l
    );
    Ok(())
}
