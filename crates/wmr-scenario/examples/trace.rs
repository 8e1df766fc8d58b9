//! Print a few columns of a run over time:
//! `cargo run --release -p wmr-scenario --example trace -- paper-line aukf [q|r|both]`.

use wmr_scenario::{Estimator, Scenario, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-line".into());
    let kind = Estimator::parse(&std::env::args().nth(2).unwrap_or_else(|| "aukf".into()))?;
    let mut sc = Scenario::load(&name)?;
    // A third argument overrides what the adaptive schemes adapt
    // ("both" is the AUKF as printed, see docs/reproduction.md R18).
    if let Some(t) = std::env::args().nth(3) {
        sc.estimator.adaptive.target = serde_json::from_str(&format!("\"{t}\""))?;
    }
    let log = simulate(&sc, kind, 0)?;
    for r in log.rows.iter().step_by(25) {
        println!(
            "t {:5.2} pos err {:7.3} est err {:7.3} nis {:9.2} var_x {:.2e} var_iL {:.2e} est iL {:6.3} iR {:6.3} d {:6.3} | true {:6.3} {:6.3} {:6.3} sat {}",
            r.t,
            r.e1.hypot(r.e2),
            (r.est_x - r.x).hypot(r.est_y - r.y),
            r.nis,
            r.var_x,
            r.var_i_l,
            r.est_i_l,
            r.est_i_r,
            r.est_delta,
            r.nominal_i_l,
            r.nominal_i_r,
            r.nominal_delta,
            r.saturated
        );
    }
    Ok(())
}
