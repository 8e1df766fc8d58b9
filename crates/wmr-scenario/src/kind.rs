//! Which estimate feeds the controller: a filter of `ukf-core` (fixed or
//! adapted noise), the oracle, or the slip-blind controller.

use serde::Serialize;

use crate::error::{Problem, ScenarioError};

/// Which estimate feeds the controller: a filter on the joint pose/slip
/// state (its form is the scenario's [`FilterForm`](crate::FilterForm)), the
/// truth (oracle), or the UKF's pose with no slip (slip-blind).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// Standard UKF with fixed Q, R (section 3(i)).
    Ukf,
    /// The paper's AUKF: covariance matching of eqs 19–20.
    Aukf,
    /// Innovation-based matching (Mohamed & Schwarz).
    Innovation,
    /// Residual-based matching (Mohamed & Schwarz).
    Residual,
    /// Forgetting factor (Akhlaghi et al.).
    Forgetting,
    /// Sage–Husa.
    SageHusa,
    /// The controller is given the true pose and the true slip.
    Oracle,
    /// The UKF's pose, but the controller assumes no slip.
    SlipBlind,
}

impl Estimator {
    /// Every kind.
    pub const ALL: [Estimator; 8] = [
        Estimator::Ukf,
        Estimator::Aukf,
        Estimator::Innovation,
        Estimator::Residual,
        Estimator::Forgetting,
        Estimator::SageHusa,
        Estimator::Oracle,
        Estimator::SlipBlind,
    ];

    /// The filters on the joint pose/slip state: the UKF and every
    /// adaptive scheme (what a robot log can be estimated with).
    pub const FILTERS: [Estimator; 6] = [
        Estimator::Ukf,
        Estimator::Aukf,
        Estimator::Innovation,
        Estimator::Residual,
        Estimator::Forgetting,
        Estimator::SageHusa,
    ];

    /// Every kind's name, as error messages list them.
    pub const NAMES: &'static str =
        "ukf, aukf, innovation, residual, forgetting, sage-husa, oracle, slip-blind";

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Ukf => "ukf",
            Estimator::Aukf => "aukf",
            Estimator::Innovation => "innovation",
            Estimator::Residual => "residual",
            Estimator::Forgetting => "forgetting",
            Estimator::SageHusa => "sage-husa",
            Estimator::Oracle => "oracle",
            Estimator::SlipBlind => "slip-blind",
        }
    }

    /// Parse a command-line name.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Invalid`] naming `filter`, with the names.
    pub fn parse(s: &str) -> Result<Self, ScenarioError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ScenarioError::invalid("filter", Problem::UnknownName(Self::NAMES)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_names_list_every_kind_and_parse_back() {
        let names: Vec<&str> = Estimator::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(names.join(", "), Estimator::NAMES);
        for k in Estimator::ALL {
            assert_eq!(Estimator::parse(k.name()), Ok(k));
        }
        assert_eq!(
            Estimator::parse("kalman"),
            Err(ScenarioError::invalid(
                "filter",
                Problem::UnknownName(Estimator::NAMES)
            ))
        );
    }
}
