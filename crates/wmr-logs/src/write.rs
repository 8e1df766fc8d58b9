//! Robot logs, truths and estimates written atomically (through
//! [`wmr_scenario::output`], which never leaves a partial file).

use std::path::Path;

use wmr_scenario::output::stream_file_atomic;
use wmr_scenario::{LogRow, ScenarioError};

use crate::estimate::Estimation;
use crate::robotlog::{RobotLog, TruthRow};

/// Write a robot log as CSV to `path` atomically.
///
/// # Errors
///
/// [`ScenarioError::Io`].
///
/// # Example
///
/// ```
/// let sc = wmr_scenario::Scenario::builtin("paper-line")?;
/// let (_, log) = wmr_logs::simulate_with_log(&sc, wmr_scenario::Estimator::Ukf, 0)?;
/// let path = std::env::temp_dir().join(format!("wmr-log-doc-{}.csv", std::process::id()));
/// wmr_logs::write::write_robot_log(&path, &log)?;
/// assert_eq!(wmr_logs::robotlog::RobotLog::read(&path)?.samples.len(), log.samples.len());
/// # std::fs::remove_file(&path).unwrap();
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
pub fn write_robot_log(path: &Path, log: &RobotLog) -> Result<(), ScenarioError> {
    stream_file_atomic(path, |w| {
        log.write(w).map_err(|e| ScenarioError::io(path, e))
    })
}

/// Write the truth of a run (`truth.csv`: pose, noisy and nominal slip)
/// to `path` atomically.
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn write_truth_csv(path: &Path, rows: &[LogRow]) -> Result<(), ScenarioError> {
    stream_file_atomic(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        for r in rows {
            c.serialize(TruthRow::of(r))
                .map_err(|e| ScenarioError::io(path, e))?;
        }
        c.flush().map_err(|e| ScenarioError::io(path, e))
    })
}

/// Write `estimate.csv` to `path` atomically.
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn write_estimate_csv(path: &Path, est: &Estimation) -> Result<(), ScenarioError> {
    stream_file_atomic(path, |w| {
        est.write_csv(w).map_err(|e| ScenarioError::io(path, e))
    })
}
