//! One function per equation of the control law.
//!
//! Every quantity of section 4.2 — `E` (eq 26), `θ_r`, `θ̇_r` (eq 27),
//! `Ė` (eq 28), `e₃` (eq 31), `v`, `ω` (eq 33) and `V` (eq 40) — and of the
//! repaired feed-forward law (R23 in `docs/reproduction.md`) and the
//! Kanayama baseline is computed here and only here. The discrete
//! controller ([`UnifiedController`](crate::UnifiedController)), its guards
//! and the continuous-time Lyapunov module ([`lyapunov`](crate::lyapunov))
//! all call these functions.
//!
//! # References
//!
//! - Cui et al., section 4.2, eqs 26–40.
//! - Kanayama, Kimura, Miyazaki, Noguchi, "A stable tracking control method
//!   for an autonomous mobile robot", ICRA 1990.

use avoidance_potential::{Hessian, Obstacle, Obstacles, Region};
use wmr_slip::Pose;

use crate::error::ControlError;
use wmr_slip::wrap_angle as wrap;

use crate::config::{Gains, KanayamaGains, Reference, SignConvention};

/// The error terms of eq 26 at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorTerms {
    /// `e = [x − x_r, y − y_r]` (eq 26's `e₁`, `e₂`).
    pub e: [f64; 2],
    /// `∇V_ob` (eqs 23–24, summed over the obstacles).
    pub grad: [f64; 2],
    /// `E = e + ∇V_ob` (eq 26).
    pub big_e: [f64; 2],
    /// `V_ob` (eq 21).
    pub v_ob: f64,
    /// The region of the pose.
    pub region: Region,
}

/// Eq 26: `e = z − z_r`, `E = e + ∇V_ob`, with `V_ob` and the region.
///
/// # Errors
///
/// [`ControlError::Collision`] inside an avoidance region,
/// [`ControlError::NonFinite`] for NaN/∞ coordinates.
///
/// # Example
///
/// ```
/// use unified_control::{equations::eq26_error, Reference};
/// use wmr_slip::Pose;
/// let r = Reference { x: 1.0, y: 2.0, ..Reference::default() };
/// let t = eq26_error(&Pose { x: 0.0, y: 0.0, theta: 0.0 }, &r, &[])?;
/// assert_eq!((t.e, t.big_e), ([-1.0, -2.0], [-1.0, -2.0])); // no obstacle: E = e
/// # Ok::<(), unified_control::ControlError>(())
/// ```
///
/// # References
///
/// Cui et al., eq 26.
pub fn eq26_error(
    pose: &Pose,
    reference: &Reference,
    obstacles: &[Obstacle],
) -> Result<ErrorTerms, ControlError> {
    let field = Obstacles(obstacles);
    let grad = field.gradient(pose.x, pose.y)?;
    let e = [pose.x - reference.x, pose.y - reference.y];
    Ok(ErrorTerms {
        e,
        grad,
        big_e: [e[0] + grad[0], e[1] + grad[1]],
        v_ob: field.value(pose.x, pose.y),
        region: field.region(pose.x, pose.y),
    })
}

/// Eq 28 with `ż` given: `Ė = ė + ∇²V_ob ż = (ż − ż_r) + H ż`.
///
/// # Example
///
/// ```
/// use unified_control::{equations::eq28_big_e_rate, Reference};
/// let r = Reference { xdot: 1.0, ..Reference::default() };
/// let h = [[0.0; 2]; 2]; // outside the detection region
/// assert_eq!(eq28_big_e_rate([3.0, 1.0], &r, &h), [2.0, 1.0]);
/// ```
///
/// # References
///
/// Cui et al., eqs 26–28.
pub fn eq28_big_e_rate(zdot: [f64; 2], reference: &Reference, hessian: &Hessian) -> [f64; 2] {
    [
        zdot[0] - reference.xdot + hessian[0][0] * zdot[0] + hessian[0][1] * zdot[1],
        zdot[1] - reference.ydot + hessian[1][0] * zdot[0] + hessian[1][1] * zdot[1],
    ]
}

/// Eq 26 (text) / eq 37: `θ_r = atan2(s E_y, s E_x)` with the sign `s` of
/// the convention (see [`SignConvention`]).
///
/// # Example
///
/// ```
/// use unified_control::{equations::eq26_theta_r, SignConvention};
/// // The robot 1 m behind its goal along x: E = (−1, 0), it faces +x.
/// assert_eq!(eq26_theta_r([-1.0, 0.0], SignConvention::Forward), 0.0);
/// ```
///
/// # References
///
/// Cui et al., section 4.2.1, Theorem 1 and eq 37.
pub fn eq26_theta_r(big_e: [f64; 2], convention: SignConvention) -> f64 {
    let (s, _) = convention.signs();
    libm::atan2(s * big_e[1], s * big_e[0])
}

/// Eq 27: the rate of the direction of a planar vector `a`,
/// `(a_x ȧ_y − a_y ȧ_x)/‖a‖²`. With `a = E` it is `θ̇_r` of the printed law
/// (the sign of the convention cancels); with `a = w` it is `θ̇_r` of the
/// feed-forward law (R23). Zero for `a = 0`.
///
/// # Example
///
/// ```
/// use unified_control::equations::eq27_direction_rate;
/// // (1, 0) turning towards (1, 1) at unit rate of its tip: 1 rad/s.
/// assert_eq!(eq27_direction_rate([1.0, 0.0], [0.0, 1.0]), 1.0);
/// ```
///
/// # References
///
/// Cui et al., eq 27.
pub fn eq27_direction_rate(a: [f64; 2], adot: [f64; 2]) -> f64 {
    let n2 = a[0] * a[0] + a[1] * a[1];
    if n2 > 0.0 {
        (a[0] * adot[1] - a[1] * adot[0]) / n2
    } else {
        0.0
    }
}

/// Eq 31: `e₃ = θ − θ_r`, wrapped into `[−π, π)`.
///
/// # Example
///
/// ```
/// use unified_control::equations::eq31_e3;
/// assert!((eq31_e3(3.0, -3.0) - (6.0 - 2.0 * core::f64::consts::PI)).abs() < 1e-12);
/// ```
///
/// # References
///
/// Cui et al., eq 31.
pub fn eq31_e3(theta: f64, theta_r: f64) -> f64 {
    wrap(theta - theta_r)
}

/// Eq 33, `v`: `v = s_v k₁ ‖E‖ (cos e₃ + δ̂ sin e₃)` with the sign `s_v` of
/// the convention.
///
/// # Example
///
/// ```
/// use unified_control::{equations::eq33_v, Gains, SignConvention};
/// let v = eq33_v(&Gains::PAPER, [-0.04, 0.0], 0.0, 0.0, SignConvention::Forward);
/// assert!((v - 2.0).abs() < 1e-12); // the 4 cm lag of R16 gives v_r = 2 m/s
/// ```
///
/// # References
///
/// Cui et al., eq 33.
pub fn eq33_v(
    gains: &Gains,
    big_e: [f64; 2],
    e3: f64,
    delta_hat: f64,
    convention: SignConvention,
) -> f64 {
    let (_, s_v) = convention.signs();
    let rho = libm::hypot(big_e[0], big_e[1]);
    let (s, c) = libm::sincos(e3);
    s_v * gains.k1 * rho * (c + delta_hat * s)
}

/// Eq 33, `ω`: `ω = −k₂ e₃ + θ̂̇_r`.
///
/// # Example
///
/// ```
/// use unified_control::{equations::eq33_omega, Gains};
/// assert_eq!(eq33_omega(&Gains::PAPER, 0.1, 0.5), -1.5);
/// ```
///
/// # References
///
/// Cui et al., eq 33.
pub fn eq33_omega(gains: &Gains, e3: f64, theta_r_rate: f64) -> f64 {
    -gains.k2 * e3 + theta_r_rate
}

/// Eq 40: `V = ½(e₁² + e₂² + e₃²) + V_ob`.
///
/// # Example
///
/// ```
/// use unified_control::equations::eq40_lyapunov;
/// assert_eq!(eq40_lyapunov([3.0, 4.0], 0.0, 1.0), 13.5);
/// ```
///
/// # References
///
/// Cui et al., eq 40.
pub fn eq40_lyapunov(e: [f64; 2], e3: f64, v_ob: f64) -> f64 {
    0.5 * (e[0] * e[0] + e[1] * e[1] + e3 * e3) + v_ob
}

/// R23, the feedback magnitude `σ(ρ)` and its derivative `σ'(ρ)`:
/// `σ = k₁ρ` without a limit, `σ = v̄ tanh(k₁ρ/v̄)` with the limit `v̄`
/// (smooth, `σ ≤ v̄`, `σ ≈ k₁ρ` for small `ρ`).
///
/// # Example
///
/// ```
/// use unified_control::equations::r23_feedback;
/// assert_eq!(r23_feedback(2.0, 0.1, None), (0.2, 2.0));
/// let (s, _) = r23_feedback(2.0, 100.0, Some(1.5));
/// assert!((s - 1.5).abs() < 1e-12);
/// ```
///
/// # References
///
/// `docs/reproduction.md`, R23.
pub fn r23_feedback(k1: f64, rho: f64, limit: Option<f64>) -> (f64, f64) {
    match limit {
        None => (k1 * rho, k1),
        Some(vbar) => {
            let t = libm::tanh(k1 * rho / vbar);
            (vbar * t, k1 * (1.0 - t * t))
        }
    }
}

/// R23, the desired planar velocity `w = ż_r − σ(‖E‖) E/‖E‖`: the
/// reference velocity fed forward plus the (bounded) feedback along `−E`.
///
/// # Example
///
/// ```
/// use unified_control::{equations::r23_desired_velocity, Reference};
/// let r = Reference { xdot: 2.0, ..Reference::default() };
/// // On the reference (E = 0) the robot is asked for the reference's velocity.
/// assert_eq!(r23_desired_velocity(&r, [0.0, 0.0], 5.0, None), [2.0, 0.0]);
/// assert_eq!(r23_desired_velocity(&r, [0.0, 0.1], 5.0, None), [2.0, -0.5]);
/// ```
///
/// # References
///
/// `docs/reproduction.md`, R23.
pub fn r23_desired_velocity(
    reference: &Reference,
    big_e: [f64; 2],
    k1: f64,
    limit: Option<f64>,
) -> [f64; 2] {
    r23_desired_velocity_at(reference, big_e, k1, &Feedback::at(big_e, k1, limit))
}

/// R23's feedback at one `E`: `ρ = ‖E‖`, `σ(ρ)` and `σ'(ρ)`
/// ([`r23_feedback`]), evaluated once for both [`r23_desired_velocity`] and
/// [`r23_desired_velocity_rate`] at the same point (the law's point and its
/// `θ̇_r`), with the same bits as each of them alone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Feedback {
    /// `ρ = ‖E‖`.
    rho: f64,
    /// `σ(ρ)`.
    sigma: f64,
    /// `σ'(ρ)`.
    dsigma: f64,
}

impl Feedback {
    /// The feedback at `E` with gain `k₁` and limit `v̄`.
    pub(crate) fn at(big_e: [f64; 2], k1: f64, limit: Option<f64>) -> Self {
        let rho = libm::hypot(big_e[0], big_e[1]);
        let (sigma, dsigma) = r23_feedback(k1, rho, limit);
        Self { rho, sigma, dsigma }
    }
}

/// [`r23_desired_velocity`] with the feedback at `E` given.
pub(crate) fn r23_desired_velocity_at(
    reference: &Reference,
    big_e: [f64; 2],
    k1: f64,
    f: &Feedback,
) -> [f64; 2] {
    let g = if f.rho > 0.0 { f.sigma / f.rho } else { k1 };
    [reference.xdot - g * big_e[0], reference.ydot - g * big_e[1]]
}

/// R23, `ẇ = z̈_r − J Ė` with `J = (σ/ρ)(I − ÊÊᵀ) + σ'(ρ) ÊÊᵀ` the
/// Jacobian of `σ(‖E‖) E/‖E‖`.
///
/// # Example
///
/// ```
/// use unified_control::{equations::r23_desired_velocity_rate, Reference};
/// let r = Reference::default();
/// assert_eq!(r23_desired_velocity_rate(&r, [0.0, 0.0], [1.0, 0.0], 5.0, None), [-5.0, 0.0]);
/// ```
///
/// # References
///
/// `docs/reproduction.md`, R23.
pub fn r23_desired_velocity_rate(
    reference: &Reference,
    big_e: [f64; 2],
    big_e_rate: [f64; 2],
    k1: f64,
    limit: Option<f64>,
) -> [f64; 2] {
    let f = Feedback::at(big_e, k1, limit);
    r23_desired_velocity_rate_at(reference, big_e, big_e_rate, k1, &f)
}

/// [`r23_desired_velocity_rate`] with the feedback at `E` given.
pub(crate) fn r23_desired_velocity_rate_at(
    reference: &Reference,
    big_e: [f64; 2],
    big_e_rate: [f64; 2],
    k1: f64,
    f: &Feedback,
) -> [f64; 2] {
    let rho = f.rho;
    let (radial, tangential, u) = if rho > 0.0 {
        (f.dsigma, f.sigma / rho, [big_e[0] / rho, big_e[1] / rho])
    } else {
        (k1, k1, [1.0, 0.0])
    };
    let along = u[0] * big_e_rate[0] + u[1] * big_e_rate[1];
    let j_edot = [
        tangential * (big_e_rate[0] - along * u[0]) + radial * along * u[0],
        tangential * (big_e_rate[1] - along * u[1]) + radial * along * u[1],
    ];
    [reference.xddot - j_edot[0], reference.yddot - j_edot[1]]
}

/// R23, `θ_r = atan2(w_y, w_x) + atan δ̂`: the heading whose slipping
/// motion direction `θ − atan δ̂` (eq 9) is along `w`.
///
/// # Example
///
/// ```
/// use unified_control::equations::r23_theta_r;
/// assert_eq!(r23_theta_r([2.0, 0.0], 0.0), 0.0);
/// assert!((r23_theta_r([2.0, 0.0], 0.1) - 0.1f64.atan()).abs() < 1e-15);
/// ```
///
/// # References
///
/// `docs/reproduction.md`, R23; Cui et al., eq 9.
pub fn r23_theta_r(w: [f64; 2], delta_hat: f64) -> f64 {
    r23_theta_r_at(w, libm::atan(delta_hat))
}

/// [`r23_theta_r`] with the slip offset `atan δ̂` given.
pub(crate) fn r23_theta_r_at(w: [f64; 2], slip_offset: f64) -> f64 {
    libm::atan2(w[1], w[0]) + slip_offset
}

/// The slipping motion direction `d(θ) = (cos θ + δ sin θ, sin θ − δ cos θ)`
/// of eq 9 (`ż = v d(θ)`): `wmr-slip`'s, the one the pose rate is formed
/// along.
pub(crate) use wmr_slip::motion_direction;

/// R23, `v = w·d(θ)/‖d(θ)‖²`: the speed whose motion `v d(θ)` is the
/// projection of `w` on the direction the robot can move in.
///
/// # Example
///
/// ```
/// use unified_control::equations::r23_v;
/// assert!((r23_v([2.0, 0.0], 0.0, 0.0) - 2.0).abs() < 1e-15);
/// assert!(r23_v([2.0, 0.0], core::f64::consts::FRAC_PI_2, 0.0).abs() < 1e-15);
/// ```
///
/// # References
///
/// `docs/reproduction.md`, R23; Cui et al., eq 9.
pub fn r23_v(w: [f64; 2], theta: f64, delta_hat: f64) -> f64 {
    r23_v_along(w, motion_direction(theta, delta_hat))
}

/// [`r23_v`] with the motion direction `d(θ)` given.
pub(crate) fn r23_v_along(w: [f64; 2], d: [f64; 2]) -> f64 {
    (w[0] * d[0] + w[1] * d[1]) / (d[0] * d[0] + d[1] * d[1])
}

/// R23, `ω = θ̂̇_r − k₂ e₃ − ‖w‖ (E·n) sinc e₃`, with `n` the unit normal
/// (left) of the motion direction `d(θ)`. The last term cancels the
/// cross term `‖w‖ sin e₃ (E·n)` that a heading error leaves in `E·ż`, so
/// `V̇ = ∇V_ob·ż_r − σ(‖E‖)‖E‖ − k₂e₃² + e₃ η`.
///
/// # Example
///
/// ```
/// use unified_control::{equations::r23_omega, Gains};
/// // Aligned (e₃ = 0) and on the reference: ω is the reference's turn rate.
/// assert_eq!(r23_omega(&Gains::PAPER, 0.0, 0.2, [2.0, 0.0], [0.0, 0.0], 0.0, 0.0), 0.2);
/// ```
///
/// # References
///
/// `docs/reproduction.md`, R23.
pub fn r23_omega(
    gains: &Gains,
    e3: f64,
    theta_r_rate: f64,
    w: [f64; 2],
    big_e: [f64; 2],
    theta: f64,
    delta_hat: f64,
) -> f64 {
    let d = motion_direction(theta, delta_hat);
    let w_norm = libm::hypot(w[0], w[1]);
    r23_omega_along(gains, e3, theta_r_rate, w_norm, big_e, d)
}

/// [`r23_omega`] with `‖w‖` and the motion direction `d(θ)` given.
pub(crate) fn r23_omega_along(
    gains: &Gains,
    e3: f64,
    theta_r_rate: f64,
    w_norm: f64,
    big_e: [f64; 2],
    d: [f64; 2],
) -> f64 {
    let dn = libm::hypot(d[0], d[1]);
    let n = [-d[1] / dn, d[0] / dn];
    let sinc = if e3.abs() < 1e-8 {
        1.0 - e3 * e3 / 6.0
    } else {
        libm::sin(e3) / e3
    };
    let e_n = big_e[0] * n[0] + big_e[1] * n[1];
    eq33_omega(gains, e3, theta_r_rate) - w_norm * e_n * sinc
}

/// The Kanayama et al. (1990) tracking law on the *virtual* reference
/// `z_r − ∇V_ob` (so that `E` replaces `e` and the avoidance potential acts
/// as in the unified law), for the slipping robot seen as a unicycle with
/// heading `θ − atan δ̂` and speed `v √(1 + δ̂²)` (eq 9):
///
/// - errors in the robot frame: `x_e = −(E_x cos θ' + E_y sin θ')`,
///   `y_e = E_x sin θ' − E_y cos θ'`, `θ_e = θ_ref − θ'`, with
///   `θ' = θ − atan δ̂` and `θ_ref` the direction of `ż_r`;
/// - `v' = v_r cos θ_e + k_x x_e`, `ω = ω_r + v_r (k_y y_e + k_θ sin θ_e)`,
///   `v = v'/√(1 + δ̂²)`.
///
/// Returns `(θ_r, v, ω)` with `θ_r = θ_ref + atan δ̂` (so `e₃ = −θ_e`).
/// Without reference motion (`‖ż_r‖ = 0`) the heading error is taken as
/// zero: Kanayama's law needs a moving reference to turn.
///
/// # Example
///
/// ```
/// use unified_control::{equations::kanayama, KanayamaGains, Reference};
/// use wmr_slip::Pose;
/// let r = Reference { xdot: 2.0, ..Reference::default() };
/// let (theta_r, v, w) = kanayama(&KanayamaGains::default(), &Pose::default(), 0.0, &r, [0.0, 0.0]);
/// assert_eq!((theta_r, v, w), (0.0, 2.0, 0.0)); // on the reference: pure feed-forward
/// ```
///
/// # References
///
/// Kanayama, Kimura, Miyazaki, Noguchi, "A stable tracking control method
/// for an autonomous mobile robot", ICRA 1990, eq (4).
pub fn kanayama(
    gains: &KanayamaGains,
    pose: &Pose,
    delta_hat: f64,
    reference: &Reference,
    big_e: [f64; 2],
) -> (f64, f64, f64) {
    let phi = libm::atan(delta_hat);
    let heading = pose.theta - phi;
    let v_r = libm::hypot(reference.xdot, reference.ydot);
    let (theta_ref, omega_r) = if v_r > 0.0 {
        (
            libm::atan2(reference.ydot, reference.xdot),
            eq27_direction_rate(
                [reference.xdot, reference.ydot],
                [reference.xddot, reference.yddot],
            ),
        )
    } else {
        (heading, 0.0)
    };
    let (s, c) = libm::sincos(heading);
    let x_e = -(big_e[0] * c + big_e[1] * s);
    let y_e = big_e[0] * s - big_e[1] * c;
    let theta_e = wrap(theta_ref - heading);
    let (s_e, c_e) = libm::sincos(theta_e);
    let v_eff = v_r * c_e + gains.kx * x_e;
    let omega = omega_r + v_r * (gains.ky * y_e + gains.ktheta * s_e);
    let scale = libm::sqrt(1.0 + delta_hat * delta_hat);
    (theta_ref + phi, v_eff / scale, omega)
}
