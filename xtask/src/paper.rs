//! The paper's printed values (Cui et al.), in one place: shown beside
//! ours in the columns labelled as the paper's, never fed into a result.

/// `(filter, parameter, max, mean)` as printed in the paper.
pub type PaperTable = [(&'static str, &'static str, f64, f64); 6];

/// Cui et al., Table 1 (straight line): the paper's numbers, shown only in
/// the columns labelled as the paper's.
pub const PAPER_TABLE1: PaperTable = [
    ("UKF", "i_L", 0.2273, 0.0032),
    ("UKF", "i_R", 0.0682, 0.0033),
    ("UKF", "delta", 0.0205, 0.0042),
    ("AUKF", "i_L", 0.1774, 0.0018),
    ("AUKF", "i_R", 0.0465, 0.0017),
    ("AUKF", "delta", 0.0052, 0.0012),
];

/// Cui et al., Table 2 (circle): the paper's numbers.
pub const PAPER_TABLE2: PaperTable = [
    ("UKF", "i_L", 0.3997, 0.0033),
    ("UKF", "i_R", 0.1398, 0.0023),
    ("UKF", "delta", 0.4897, 0.0048),
    ("AUKF", "i_L", 0.3245, 0.0023),
    ("AUKF", "i_R", 0.1138, 0.0012),
    ("AUKF", "delta", 0.2686, 0.0037),
];

/// The paper's settling claims of section 5.2 (s), for comparison only:
/// `(experiment, simulation study it is compared with, seconds)`.
pub const PAPER_SETTLING: [(&str, &str, f64); 2] = [
    ("exp-line", "paper-line", 3.5),
    ("exp-circle", "paper-circle", 4.2),
];

/// The paper's settling time for a study (an experiment or the simulation
/// study compared with it).
pub fn paper_settling(study: &str) -> Option<f64> {
    PAPER_SETTLING
        .iter()
        .find(|(e, s, _)| *e == study || *s == study)
        .map(|(_, _, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_settling_time_is_found_by_experiment_or_study() {
        assert_eq!(paper_settling("exp-line"), Some(3.5));
        assert_eq!(paper_settling("paper-circle"), Some(4.2));
        assert_eq!(paper_settling("other"), None);
    }
}
