//! The one verdict type of every claim `cargo xtask reproduce` checks:
//! what is claimed, whether it holds, and the numbers that decide it.
//! Each task decides its verdicts from typed data (and tests them there);
//! the Markdown only formats them.

/// A claim checked on computed results. `C` is the task's claim (its
/// study, target or wording), `E` the evidence it was decided on.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict<C, E = ()> {
    /// What is claimed.
    pub claim: C,
    /// Whether it holds.
    pub holds: bool,
    /// The numbers that decide it.
    pub evidence: E,
}

impl<C, E> Verdict<C, E> {
    /// A verdict.
    pub fn new(claim: C, holds: bool, evidence: E) -> Self {
        Self {
            claim,
            holds,
            evidence,
        }
    }
}

/// How many of `verdicts` hold.
pub fn held<C, E>(verdicts: &[Verdict<C, E>]) -> usize {
    verdicts.iter().filter(|v| v.holds).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_counts_the_verdicts_that_hold() {
        let v = [
            Verdict::new("a", true, 1.0),
            Verdict::new("b", false, 2.0),
            Verdict::new("c", true, 3.0),
        ];
        assert_eq!(held(&v), 2);
        assert_eq!(held::<&str, ()>(&[]), 0);
    }
}
