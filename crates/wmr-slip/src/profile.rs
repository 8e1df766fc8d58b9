//! Time profiles of the true slip, for simulation.

use alloc::boxed::Box;
use alloc::vec::Vec;

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::SlipError;
use crate::params::SlipParams;

/// A scalar function of time, composable.
///
/// # Example
///
/// The paper's straight-line δ: zero before t = 8 s, then 0.1 sin(0.2 t).
///
/// ```
/// use wmr_slip::Profile;
/// let p = Profile::Step {
///     t0: 8.0,
///     before: Box::new(Profile::Constant { value: 0.0 }),
///     after: Box::new(Profile::Sinusoid { offset: 0.0, amplitude: 0.1, omega: 0.2, phase: 0.0 }),
/// };
/// assert_eq!(p.eval(7.9), 0.0);
/// assert!((p.eval(10.0) - 0.1 * 2.0f64.sin()).abs() < 1e-15);
/// ```
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)
)]
#[non_exhaustive]
pub enum Profile {
    /// A constant.
    Constant {
        /// The value.
        value: f64,
    },
    /// `before(t)` for `t < t0`, `after(t)` from `t0` on (an abrupt change,
    /// Remark 4).
    Step {
        /// Switching time (s).
        t0: f64,
        /// Profile before the switch.
        before: Box<Profile>,
        /// Profile from the switch on.
        after: Box<Profile>,
    },
    /// `offset + amplitude · sin(omega · t + phase)` (`phase = π/2` for a
    /// cosine).
    Sinusoid {
        /// Offset.
        offset: f64,
        /// Amplitude.
        amplitude: f64,
        /// Angular frequency (rad/s).
        omega: f64,
        /// Phase (rad).
        phase: f64,
    },
    /// The profile of the last segment whose `from ≤ t` (the first segment
    /// before all of them). Segments must be sorted by `from`.
    Piecewise {
        /// The segments.
        segments: Vec<Segment>,
    },
    /// The sum of several profiles.
    Sum {
        /// The terms.
        terms: Vec<Profile>,
    },
}

/// One segment of a [`Profile::Piecewise`].
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Segment {
    /// Start time of the segment (s).
    pub from: f64,
    /// The profile on it.
    pub profile: Profile,
}

impl Profile {
    /// A constant profile.
    pub fn constant(value: f64) -> Self {
        Profile::Constant { value }
    }

    /// The value at time `t`.
    pub fn eval(&self, t: f64) -> f64 {
        match self {
            Profile::Constant { value } => *value,
            Profile::Step { t0, before, after } => {
                if t < *t0 {
                    before.eval(t)
                } else {
                    after.eval(t)
                }
            }
            Profile::Sinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => offset + amplitude * libm::sin(omega * t + phase),
            Profile::Piecewise { segments } => {
                let mut cur = segments.first();
                for s in segments {
                    if s.from <= t {
                        cur = Some(s);
                    }
                }
                cur.map_or(0.0, |s| s.profile.eval(t))
            }
            Profile::Sum { terms } => terms.iter().map(|p| p.eval(t)).sum(),
        }
    }

    /// Check every number is finite and piecewise segments are sorted and
    /// non-empty.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidProfile`].
    pub fn validate(&self) -> Result<(), SlipError> {
        let finite = |v: f64, what| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SlipError::InvalidProfile(what))
            }
        };
        match self {
            Profile::Constant { value } => finite(*value, "constant value is not finite"),
            Profile::Step { t0, before, after } => {
                finite(*t0, "step time t0 is not finite")?;
                before.validate()?;
                after.validate()
            }
            Profile::Sinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => {
                for v in [offset, amplitude, omega, phase] {
                    finite(*v, "sinusoid parameter is not finite")?;
                }
                Ok(())
            }
            Profile::Piecewise { segments } => {
                if segments.is_empty() {
                    return Err(SlipError::InvalidProfile(
                        "piecewise profile has no segments",
                    ));
                }
                for w in segments.windows(2) {
                    if !(w[0].from < w[1].from) {
                        return Err(SlipError::InvalidProfile(
                            "piecewise segments are not sorted by `from`",
                        ));
                    }
                }
                for s in segments {
                    finite(s.from, "segment start is not finite")?;
                    s.profile.validate()?;
                }
                Ok(())
            }
            Profile::Sum { terms } => terms.iter().try_for_each(Profile::validate),
        }
    }
}

/// Additive Gaussian noise on each slip parameter, clipped to an amplitude
/// (the paper: "Gaussian white noise, their amplitudes lie within
/// [−0.1, 0.1]").
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SlipNoise {
    /// Standard deviation of the Gaussian.
    pub std: f64,
    /// Samples are clipped to `[−clip, clip]`.
    pub clip: f64,
}

impl SlipNoise {
    /// Check `std ≥ 0` and `clip > 0`, both finite.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidProfile`].
    pub fn validate(&self) -> Result<(), SlipError> {
        if !(self.std.is_finite() && self.std >= 0.0) {
            return Err(SlipError::InvalidProfile(
                "noise std must be finite and >= 0",
            ));
        }
        if !(self.clip.is_finite() && self.clip > 0.0) {
            return Err(SlipError::InvalidProfile(
                "noise clip must be finite and > 0",
            ));
        }
        Ok(())
    }

    /// One clipped sample.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let g: f64 = StandardNormal.sample(rng);
        (self.std * g).clamp(-self.clip, self.clip)
    }
}

/// The true slip over time: one [`Profile`] per parameter, plus optional
/// noise.
///
/// # Example
///
/// ```
/// use rand::SeedableRng;
/// use wmr_slip::{Profile, SlipNoise, SlipProfile};
/// let p = SlipProfile {
///     i_l: Profile::constant(0.15),
///     i_r: Profile::constant(-0.15),
///     delta: Profile::constant(0.0),
///     noise: Some(SlipNoise { std: 0.03, clip: 0.1 }),
/// };
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
/// let s = p.sample(3.0, &mut rng);
/// assert!((s.i_l - 0.15).abs() <= 0.1 && p.nominal(3.0).i_l == 0.15);
/// ```
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SlipProfile {
    /// Left longitudinal slip `i_L(t)`.
    pub i_l: Profile,
    /// Right longitudinal slip `i_R(t)`.
    pub i_r: Profile,
    /// Lateral slip `δ(t)`.
    pub delta: Profile,
    /// Optional noise added to each parameter at every sample.
    #[cfg_attr(feature = "serde", serde(default))]
    pub noise: Option<SlipNoise>,
}

impl SlipProfile {
    /// A constant slip without noise.
    pub fn constant(s: SlipParams) -> Self {
        Self {
            i_l: Profile::constant(s.i_l),
            i_r: Profile::constant(s.i_r),
            delta: Profile::constant(s.delta),
            noise: None,
        }
    }

    /// The noise-free slip at `t`.
    pub fn nominal(&self, t: f64) -> SlipParams {
        SlipParams {
            i_l: self.i_l.eval(t),
            i_r: self.i_r.eval(t),
            delta: self.delta.eval(t),
        }
    }

    /// The slip at `t` with noise drawn from `rng` (three draws, in the
    /// order i_L, i_R, δ, whether or not noise is configured: the RNG
    /// stream does not depend on the configuration).
    pub fn sample<R: Rng + ?Sized>(&self, t: f64, rng: &mut R) -> SlipParams {
        let mut s = self.nominal(t);
        let zero = SlipNoise {
            std: 0.0,
            clip: 1.0,
        };
        let n = self.noise.unwrap_or(zero);
        s.i_l += n.sample(rng);
        s.i_r += n.sample(rng);
        s.delta += n.sample(rng);
        s
    }

    /// Validate the three profiles and the noise.
    ///
    /// # Errors
    ///
    /// [`SlipError::InvalidProfile`].
    pub fn validate(&self) -> Result<(), SlipError> {
        self.i_l.validate()?;
        self.i_r.validate()?;
        self.delta.validate()?;
        if let Some(n) = &self.noise {
            n.validate()?;
        }
        Ok(())
    }
}
