//! Which estimator feeds the controller.

use serde::Serialize;

use crate::error::{Problem, ScenarioError};

/// Which estimator feeds the controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterKind {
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

impl FilterKind {
    /// Every kind.
    pub const ALL: [FilterKind; 8] = [
        FilterKind::Ukf,
        FilterKind::Aukf,
        FilterKind::Innovation,
        FilterKind::Residual,
        FilterKind::Forgetting,
        FilterKind::SageHusa,
        FilterKind::Oracle,
        FilterKind::SlipBlind,
    ];

    /// Every kind's name, as error messages list them.
    pub const NAMES: &'static str =
        "ukf, aukf, innovation, residual, forgetting, sage-husa, oracle, slip-blind";

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Ukf => "ukf",
            FilterKind::Aukf => "aukf",
            FilterKind::Innovation => "innovation",
            FilterKind::Residual => "residual",
            FilterKind::Forgetting => "forgetting",
            FilterKind::SageHusa => "sage-husa",
            FilterKind::Oracle => "oracle",
            FilterKind::SlipBlind => "slip-blind",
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
        let names: Vec<&str> = FilterKind::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(names.join(", "), FilterKind::NAMES);
        for k in FilterKind::ALL {
            assert_eq!(FilterKind::parse(k.name()), Ok(k));
        }
        assert_eq!(
            FilterKind::parse("kalman"),
            Err(ScenarioError::invalid(
                "filter",
                Problem::UnknownName(FilterKind::NAMES)
            ))
        );
    }
}
