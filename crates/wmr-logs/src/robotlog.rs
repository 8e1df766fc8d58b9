//! A robot's log: the CSV format that `wmr estimate` and `wmr tune` read and
//! `wmr run --export-log` writes (`docs/robot-logs.md`).
//!
//! One header row, then one row per time at which anything was recorded:
//!
//! | column | unit | meaning |
//! |---|---|---|
//! | `t` | s | time; strictly increasing; rows may be irregular |
//! | `omega_l`, `omega_r` | rad/s | the wheel speeds the encoders report over the interval that ends at this row (the input of the prediction into it); empty: the last speeds given hold |
//! | or `v`, `omega` | m/s, rad/s | the body velocity a robot's odometry reports instead (a TurtleBot's `/odom` twist), same timing; converted to wheel speeds through the scenario's robot (eq 8 without slip, [`RobotLog::in_wheel_speeds`]) |
//! | `x`, `y`, `theta` | m, m, rad | a pose measurement (a camera) |
//! | `odom_x`, `odom_y`, `odom_theta` | m, m, rad | the wheel odometry's pose, fused as a measurement |
//! | `heading` | rad | a heading measurement alone |
//! | `vx`, `vy`, `vtheta` | m/s, m/s, rad/s | the velocities `[ẋ, ẏ, θ̇]` over the interval that ends at this row |
//!
//! Only `t` and one input pair (`omega_l`, `omega_r` or `v`, `omega`, not
//! both) are required; the measurement columns
//! come in whole groups, in any order. An empty cell means "not measured at
//! this row"; a group is measured in full or not at all. Lines starting with
//! `#` are comments.

use std::io::Read;
use std::path::Path;

use serde::Serialize;

use wmr_scenario::{LogRow, Quantity, ScenarioError};

pub use crate::channel::Channel;
use crate::error::LogError;
use crate::problem::LogProblem;

/// The most rows a log may have (two hours at 50 Hz): the pass keeps a
/// record per row for the smoother.
pub const MAX_LOG_ROWS: usize = 360_000;

/// Which input a log's rows carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Input {
    /// Wheel speeds `omega_l, omega_r` (rad/s), the filter's own input.
    #[default]
    Wheels,
    /// The body velocity `v, omega` (m/s, rad/s) of the robot's odometry.
    /// Through the scenario's robot `(r, b)` it becomes the wheel speeds
    /// `ω_L = (v − ω b/2)/r`, `ω_R = (v + ω b/2)/r`; the slip states then
    /// absorb the odometry's own scale errors as well as the wheels' slip
    /// (`1 − i_L`, `1 − i_R` scale the odometry's left and right wheel arcs,
    /// δ its sideways drift).
    Body,
}

impl Input {
    /// The input's two column names.
    pub fn columns(self) -> [&'static str; 2] {
        match self {
            Input::Wheels => ["omega_l", "omega_r"],
            Input::Body => ["v", "omega"],
        }
    }
}

/// One row of a log.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// The input pair over the interval that ends here, if given:
    /// `[omega_l, omega_r]`, or `[v, omega]` in a log whose
    /// [`RobotLog::input`] is [`Input::Body`].
    pub wheels: Option<[f64; 2]>,
    /// The reading of each channel (indexed as [`Channel::ALL`]; a
    /// heading is the first entry).
    pub readings: [Option<[f64; 3]>; 4],
}

impl Sample {
    /// The reading of channel `c` (its first `c.dim()` values), if any.
    pub fn reading(&self, c: Channel) -> Option<&[f64]> {
        self.readings[c.index()].as_ref().map(|r| &r[..c.dim()])
    }

    /// Set the reading of channel `c` (the first `c.dim()` values count).
    pub fn set_reading(&mut self, c: Channel, values: [f64; 3]) {
        self.readings[c.index()] = Some(values);
    }
}

/// A robot's log: which channels its header has, and its rows.
///
/// # Example
///
/// ```
/// use wmr_logs::robotlog::{Channel, RobotLog};
/// let text = "t,omega_l,omega_r,heading\n0,,,0.1\n0.02,8,8,\n0.04,8,8.5,0.12\n";
/// let log = RobotLog::parse(text.as_bytes(), "log.csv")?;
/// assert_eq!(log.channels, vec![Channel::Heading]);
/// assert_eq!(log.samples[2].reading(Channel::Heading), Some(&[0.12][..]));
/// assert!(log.samples[1].reading(Channel::Heading).is_none());
/// // A time that does not increase is refused with its line number.
/// let bad = "t,omega_l,omega_r\n0,0,0\n0.02,0,0\n0.02,0,0\n";
/// let e = RobotLog::parse(bad.as_bytes(), "log.csv").unwrap_err().to_string();
/// assert!(e.starts_with("log.csv:4:"), "{e}");
/// # Ok::<(), wmr_logs::LogError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RobotLog {
    /// Which input pair the rows carry.
    pub input: Input,
    /// The measurement channels the header has, in [`Channel::ALL`] order.
    pub channels: Vec<Channel>,
    /// The rows, in time order.
    pub samples: Vec<Sample>,
}

/// Where a header column goes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    Time,
    Wheel(usize),
    Body(usize),
    Reading(Channel, usize),
}

fn slot_of(name: &str) -> Option<Slot> {
    match name {
        "t" => Some(Slot::Time),
        "omega_l" => Some(Slot::Wheel(0)),
        "omega_r" => Some(Slot::Wheel(1)),
        "v" => Some(Slot::Body(0)),
        "omega" => Some(Slot::Body(1)),
        _ => Channel::ALL.into_iter().find_map(|c| {
            c.columns()
                .iter()
                .position(|&n| n == name)
                .map(|i| Slot::Reading(c, i))
        }),
    }
}

impl RobotLog {
    /// Read a log file.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Io`] if it cannot be read; otherwise as
    /// [`parse`](Self::parse).
    pub fn read(path: &Path) -> Result<Self, LogError> {
        let file = std::fs::File::open(path).map_err(|e| {
            LogError::from(ScenarioError::Io {
                path: path.display().to_string(),
                cause: e.into(),
            })
        })?;
        Self::parse(std::io::BufReader::new(file), &path.display().to_string())
    }

    /// Parse a log from `input`; errors name `name` and the line.
    ///
    /// # Errors
    ///
    /// [`LogError::BadLog`] with the line number: an unknown,
    /// repeated or missing column, a partial group in the header or in a
    /// row, a field that is not a finite number, a `t` that does not
    /// increase, a row with the wrong number of fields, a prediction
    /// before any wheel speeds, no rows; [`ScenarioError::TooLarge`] above
    /// [`MAX_LOG_ROWS`] rows.
    pub fn parse<R: Read>(input: R, name: &str) -> Result<Self, LogError> {
        let bad = |line: u64, problem: LogProblem| bad_log(name, line, problem);
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(input);
        let mut records = reader.records();
        let header = match records.next() {
            None => return Err(bad(1, LogProblem::Empty)),
            Some(r) => r.map_err(|e| bad(csv_line(&e), csv_problem(e)))?,
        };
        let header_line = header.position().map_or(1, |p| p.line());
        let (slots, input, channels) = parse_header(&header, name, header_line)?;
        let mut samples: Vec<Sample> = Vec::new();
        let mut wheels_seen = false;
        for record in records {
            let record = record.map_err(|e| bad(csv_line(&e), csv_problem(e)))?;
            let line = record.position().map_or(0, |p| p.line());
            if record.len() != slots.len() {
                let (got, header) = (record.len(), slots.len());
                return Err(bad(line, LogProblem::FieldCount { got, header }));
            }
            if samples.len() == MAX_LOG_ROWS {
                return Err(LogError::from(ScenarioError::TooLarge {
                    what: Quantity::LogRows,
                    requested: MAX_LOG_ROWS as u128 + 1,
                    limit: MAX_LOG_ROWS as u128,
                }));
            }
            let row = Row {
                record: &record,
                slots: &slots,
                header: &header,
                name,
                line,
            };
            let sample = row.sample(samples.last(), &mut wheels_seen)?;
            samples.push(sample);
        }
        if samples.is_empty() {
            return Err(bad(header_line + 1, LogProblem::NoRows));
        }
        Ok(Self {
            input,
            channels,
            samples,
        })
    }

    /// The log with wheel-speed input: itself if it has it; a log of body
    /// velocities converted through `robot` (eq 8 with no slip:
    /// `ω_L = (v − ω b/2)/r`, `ω_R = (v + ω b/2)/r`).
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_logs::robotlog::{Input, RobotLog};
    /// use wmr_slip::Robot;
    /// let log = RobotLog::parse("t,v,omega\n0,1,0\n0.1,1,2\n".as_bytes(), "odom.csv")?;
    /// assert_eq!(log.input, Input::Body);
    /// let w = log.in_wheel_speeds(&Robot::PAPER);
    /// assert_eq!(w.input, Input::Wheels);
    /// // v = 1 m/s, ω = 2 rad/s, r = 0.125 m, b = 0.5 m.
    /// assert_eq!(w.samples[1].wheels, Some([4.0, 12.0]));
    /// # Ok::<(), wmr_logs::LogError>(())
    /// ```
    pub fn in_wheel_speeds(&self, robot: &wmr_slip::Robot) -> std::borrow::Cow<'_, RobotLog> {
        if self.input == Input::Wheels {
            return std::borrow::Cow::Borrowed(self);
        }
        let mut out = self.clone();
        out.input = Input::Wheels;
        for s in &mut out.samples {
            s.wheels = s.wheels.map(|[v, omega]| wheels_of_body(robot, v, omega));
        }
        std::borrow::Cow::Owned(out)
    }

    /// The CSV text's header.
    fn header(&self) -> Vec<&'static str> {
        let [a, b] = self.input.columns();
        let mut h = vec!["t", a, b];
        for c in &self.channels {
            h.extend_from_slice(c.columns());
        }
        h
    }

    /// Write the log as CSV to `w` (numbers in Rust's shortest form that
    /// reads back to the same `f64`, so a written log parses back equal).
    ///
    /// # Errors
    ///
    /// The writer's I/O error.
    pub fn write<W: std::io::Write>(&self, w: W) -> Result<(), csv::Error> {
        let mut c = csv::Writer::from_writer(w);
        c.write_record(self.header())?;
        let mut row: Vec<String> = Vec::new();
        for s in &self.samples {
            row.clear();
            row.push(s.t.to_string());
            match s.wheels {
                Some([l, r]) => {
                    row.push(l.to_string());
                    row.push(r.to_string());
                }
                None => row.extend([String::new(), String::new()]),
            }
            for &ch in &self.channels {
                match s.reading(ch) {
                    Some(v) => row.extend(v.iter().map(f64::to_string)),
                    None => row.extend((0..ch.dim()).map(|_| String::new())),
                }
            }
            c.write_record(&row)?;
        }
        c.flush()?;
        Ok(())
    }
}

fn bad_log(name: &str, line: u64, problem: LogProblem) -> LogError {
    LogError::BadLog {
        path: name.to_string(),
        line,
        problem,
    }
}

/// The wheel speeds of a body velocity: eq 8 with no slip.
pub(crate) fn wheels_of_body(robot: &wmr_slip::Robot, v: f64, omega: f64) -> [f64; 2] {
    let body = wmr_slip::BodyVelocity { v, omega };
    // With no slip T⁻¹ exists for every robot: the margin cannot fail.
    match wmr_slip::wheel_speeds(robot, &wmr_slip::SlipParams::NONE, &body, 0.5) {
        Ok(w) => [w.left, w.right],
        Err(_) => [f64::NAN; 2],
    }
}

/// The header's column slots (every name known, none twice, `t` and one
/// whole input pair present; a body-velocity pair is read into the wheel
/// slots), its input, and the channels whose groups it has whole.
fn parse_header(
    header: &csv::StringRecord,
    name: &str,
    line: u64,
) -> Result<(Vec<Slot>, Input, Vec<Channel>), LogError> {
    let bad = |problem: LogProblem| bad_log(name, line, problem);
    let mut slots = Vec::with_capacity(header.len());
    for column in header {
        let column_name = || column.to_string();
        let slot = slot_of(column).ok_or_else(|| {
            bad(LogProblem::UnknownColumn {
                column: column_name(),
            })
        })?;
        if slots.contains(&slot) {
            return Err(bad(LogProblem::RepeatedColumn {
                column: column_name(),
            }));
        }
        slots.push(slot);
    }
    let has = |s: Slot| slots.contains(&s);
    let body = has(Slot::Body(0)) || has(Slot::Body(1));
    if body && (has(Slot::Wheel(0)) || has(Slot::Wheel(1))) {
        return Err(bad(LogProblem::TwoInputs));
    }
    let input = if body { Input::Body } else { Input::Wheels };
    let [a, b] = input.columns();
    let pair = |i| if body { Slot::Body(i) } else { Slot::Wheel(i) };
    for (need, slot) in [("t", Slot::Time), (a, pair(0)), (b, pair(1))] {
        if !has(slot) {
            return Err(bad(LogProblem::MissingColumn { column: need }));
        }
    }
    for s in &mut slots {
        if let Slot::Body(i) = *s {
            *s = Slot::Wheel(i);
        }
    }
    let mut channels = Vec::new();
    for c in Channel::ALL {
        let have = (0..c.dim())
            .filter(|&i| slots.contains(&Slot::Reading(c, i)))
            .count();
        if have == c.dim() {
            channels.push(c);
        } else if have > 0 {
            return Err(bad(LogProblem::PartialGroup(c)));
        }
    }
    Ok((slots, input, channels))
}

/// One data row of a log, with what it is read against.
struct Row<'a> {
    record: &'a csv::StringRecord,
    slots: &'a [Slot],
    header: &'a csv::StringRecord,
    name: &'a str,
    line: u64,
}

impl Row<'_> {
    fn bad(&self, problem: LogProblem) -> LogError {
        bad_log(self.name, self.line, problem)
    }

    /// The row as a sample: every field a finite number, `t` after the
    /// previous row's, the wheel speeds and each group given whole or not
    /// at all, and wheel speeds before the first prediction.
    fn sample(&self, prev: Option<&Sample>, wheels_seen: &mut bool) -> Result<Sample, LogError> {
        let (t, wheel, values) = self.fields()?;
        let t = t.ok_or_else(|| self.bad(LogProblem::NoTime))?;
        if let Some(prev) = prev.filter(|p| !(t > p.t)) {
            let previous = prev.t;
            return Err(self.bad(LogProblem::TimeNotIncreasing { t, previous }));
        }
        let wheels = match wheel {
            [Some(l), Some(r)] => Some([l, r]),
            [None, None] => None,
            _ => return Err(self.bad(LogProblem::HalfWheels)),
        };
        *wheels_seen |= wheels.is_some();
        if prev.is_some() && !*wheels_seen {
            return Err(self.bad(LogProblem::NoWheelsYet));
        }
        let mut sample = Sample {
            t,
            wheels,
            readings: [None; 4],
        };
        for c in Channel::ALL {
            let got = &values[c.index()][..c.dim()];
            let n = got.iter().filter(|v| v.is_some()).count();
            if n == c.dim() {
                let mut r = [0.0; 3];
                for (d, v) in r.iter_mut().zip(got) {
                    *d = v.unwrap_or_default();
                }
                sample.set_reading(c, r);
            } else if n > 0 {
                return Err(self.bad(LogProblem::PartialReading(c)));
            }
        }
        Ok(sample)
    }

    /// The row's numbers by slot (empty fields are `None`).
    #[allow(clippy::type_complexity)]
    fn fields(&self) -> Result<(Option<f64>, [Option<f64>; 2], [[Option<f64>; 3]; 4]), LogError> {
        let mut t = None;
        let mut wheel = [None; 2];
        let mut values = [[None; 3]; 4];
        for (field, (slot, column)) in self.record.iter().zip(self.slots.iter().zip(self.header)) {
            if field.is_empty() {
                continue;
            }
            let column = column.to_string();
            let v: f64 = field.parse().map_err(|_| {
                let value = field.to_string();
                self.bad(LogProblem::NotANumber {
                    column: column.clone(),
                    value,
                })
            })?;
            if !v.is_finite() {
                return Err(self.bad(LogProblem::NotFinite { column, value: v }));
            }
            match *slot {
                Slot::Time => t = Some(v),
                Slot::Wheel(i) | Slot::Body(i) => wheel[i] = Some(v),
                Slot::Reading(c, i) => values[c.index()][i] = Some(v),
            }
        }
        Ok((t, wheel, values))
    }
}

/// What the CSV reader's error says of the file: not text, unreadable, or
/// (for a typed row) not the row's shape.
fn csv_problem(e: csv::Error) -> LogProblem {
    match e.kind() {
        csv::ErrorKind::Utf8 { .. } => LogProblem::NotUtf8,
        csv::ErrorKind::Io(io) => LogProblem::Unreadable(io.into()),
        _ => LogProblem::NotATruthRow,
    }
}

fn csv_line(e: &csv::Error) -> u64 {
    e.position().map_or(0, |p| p.line())
}

/// The truth of a simulated log (`truth.csv`): pose, noisy and nominal
/// slip.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct TruthRow {
    /// Time (s).
    pub t: f64,
    /// True x (m).
    pub x: f64,
    /// True y (m).
    pub y: f64,
    /// True heading (rad).
    pub theta: f64,
    /// True (noisy) i_L.
    pub i_l: f64,
    /// True (noisy) i_R.
    pub i_r: f64,
    /// True (noisy) δ.
    pub delta: f64,
    /// Nominal i_L.
    pub nominal_i_l: f64,
    /// Nominal i_R.
    pub nominal_i_r: f64,
    /// Nominal δ.
    pub nominal_delta: f64,
}

impl TruthRow {
    /// The truth of a closed loop's step.
    pub fn of(r: &LogRow) -> Self {
        Self {
            t: r.t,
            x: r.x,
            y: r.y,
            theta: r.theta,
            i_l: r.i_l,
            i_r: r.i_r,
            delta: r.delta,
            nominal_i_l: r.nominal_i_l,
            nominal_i_r: r.nominal_i_r,
            nominal_delta: r.nominal_delta,
        }
    }

    /// Read a `truth.csv`.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Io`] if it cannot be read; [`LogError::BadLog`]
    /// with the line of a row that does not parse.
    pub fn read(path: &Path) -> Result<Vec<Self>, LogError> {
        let name = path.display().to_string();
        let mut r = csv::Reader::from_path(path)
            .map_err(|e| LogError::from(ScenarioError::io(Path::new(&name), e)))?;
        let mut out = Vec::new();
        for row in r.deserialize() {
            let row: Self = row.map_err(|e| LogError::BadLog {
                path: name.clone(),
                line: csv_line(&e),
                problem: match csv_problem(e) {
                    LogProblem::NotUtf8 => LogProblem::NotUtf8,
                    LogProblem::Unreadable(c) => LogProblem::Unreadable(c),
                    _ => LogProblem::NotATruthRow,
                },
            })?;
            if out.len() == MAX_LOG_ROWS {
                return Err(LogError::from(ScenarioError::TooLarge {
                    what: Quantity::LogRows,
                    requested: MAX_LOG_ROWS as u128 + 1,
                    limit: MAX_LOG_ROWS as u128,
                }));
            }
            out.push(row);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RobotLog, String> {
        RobotLog::parse(text.as_bytes(), "log.csv").map_err(|e| e.to_string())
    }

    fn check(cases: Vec<(&str, u64, LogProblem)>) {
        for (text, line, problem) in cases {
            let want = LogError::BadLog {
                path: "log.csv".into(),
                line,
                problem,
            };
            let got = RobotLog::parse(text.as_bytes(), "log.csv").expect_err(text);
            assert_eq!(got, want, "{text:?}");
        }
    }

    fn col(c: &str) -> String {
        c.to_string()
    }

    #[test]
    fn every_bad_header_names_its_line() {
        use LogProblem as P;
        check(vec![
            ("", 1, P::Empty),
            (
                "t,omega_l,omega_r,speed\n",
                1,
                P::UnknownColumn {
                    column: col("speed"),
                },
            ),
            (
                "t,omega_l\n0,1\n",
                1,
                P::MissingColumn { column: "omega_r" },
            ),
            (
                "t,t,omega_l,omega_r\n",
                1,
                P::RepeatedColumn { column: col("t") },
            ),
            ("t,omega_l,omega_r,x,y\n", 1, P::PartialGroup(Channel::Pose)),
            ("t,omega_l,omega_r\n", 2, P::NoRows),
        ]);
    }

    #[test]
    fn every_bad_row_names_its_line() {
        use LogProblem as P;
        check(vec![
            (
                "t,omega_l,omega_r\n0,0,0\n0.1,abc,0\n",
                3,
                P::NotANumber {
                    column: col("omega_l"),
                    value: col("abc"),
                },
            ),
            (
                "t,omega_l,omega_r\n0,0,0\n0.1,inf,0\n",
                3,
                P::NotFinite {
                    column: col("omega_l"),
                    value: f64::INFINITY,
                },
            ),
            (
                "t,omega_l,omega_r\n0,0,0\n0.1,0,0\n0.05,0,0\n",
                4,
                P::TimeNotIncreasing {
                    t: 0.05,
                    previous: 0.1,
                },
            ),
            (
                "t,omega_l,omega_r\n0,0,0\n0,0,0\n",
                3,
                P::TimeNotIncreasing {
                    t: 0.0,
                    previous: 0.0,
                },
            ),
            ("t,omega_l,omega_r\n0,0,0\n,0,0\n", 3, P::NoTime),
            (
                "t,omega_l,omega_r\n0,0,0\n0.1,0\n",
                3,
                P::FieldCount { got: 2, header: 3 },
            ),
            ("t,omega_l,omega_r\n0,0,0\n0.1,1,\n", 3, P::HalfWheels),
            ("t,omega_l,omega_r\n0,,\n0.1,,\n", 3, P::NoWheelsYet),
            (
                "t,omega_l,omega_r,x,y,theta\n0,0,0,1,,2\n",
                2,
                P::PartialReading(Channel::Pose),
            ),
            (
                "# robot 7\nt,omega_l,omega_r\n0,0,0\n1,0,0\n0.5,0,0\n",
                5,
                P::TimeNotIncreasing {
                    t: 0.5,
                    previous: 1.0,
                },
            ),
        ]);
    }

    #[test]
    fn a_nan_and_bytes_that_are_not_text_are_named() {
        // A NaN field: its own variant (NaN equals nothing), and the text
        // names the line, the column and the value.
        let got = parse("t,omega_l,omega_r\n0,0,0\n0.1,NaN,0\n").unwrap_err();
        assert_eq!(got, "log.csv:3: `omega_l` = NaN is not finite");
        use LogProblem as P;
        let bytes = b"t,omega_l,omega_r\n0,0,0\n0.1,\xff,0\n";
        match RobotLog::parse(&bytes[..], "log.csv") {
            Err(LogError::BadLog {
                problem: P::NotUtf8,
                ..
            }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_log_reads_back_exactly_as_written() {
        let text = "t,omega_l,omega_r,theta,x,y,vx,vy,vtheta\n\
                    0,,,0.75,-2,-2,,,\n\
                    0.02,16.000000000000004,15.9,,,,1.4,1.41,0.001\n\
                    0.05,,,0.79,-1.97,-1.97,,,\n";
        let log = parse(text).unwrap();
        assert_eq!(log.channels, vec![Channel::Pose, Channel::Velocity]);
        assert_eq!(log.samples.len(), 3);
        assert_eq!(log.samples[1].wheels, Some([16.000000000000004, 15.9]));
        assert_eq!(log.samples[2].wheels, None);
        assert_eq!(
            log.samples[0].reading(Channel::Pose),
            Some(&[-2.0, -2.0, 0.75][..])
        );
        let mut out = Vec::new();
        log.write(&mut out).unwrap();
        let again = RobotLog::parse(out.as_slice(), "again.csv").unwrap();
        assert_eq!(again, log);
        // The written header is in the documented order.
        let first = String::from_utf8(out).unwrap();
        assert!(
            first.starts_with("t,omega_l,omega_r,x,y,theta,vx,vy,vtheta\n"),
            "{first}"
        );
    }

    #[test]
    fn too_many_rows_are_refused() {
        let mut text = String::from("t,omega_l,omega_r\n");
        for k in 0..=MAX_LOG_ROWS {
            text.push_str(&format!("{k},0,0\n"));
        }
        let e = parse(&text).unwrap_err();
        assert!(e.contains("above the limit of 360000"), "{e}");
    }
}
