//! The sigma-point measurement correction shared by the additive and
//! augmented filters (eqs 16–18).

use nalgebra::{SMatrix, SVector};

use crate::chol::{
    CholeskyPolicy, FactorOrder, factor_repairing_into, llt_solve_right, llt_solve_right_into,
    symmetrized_sum_into,
};
use crate::error::{Quantity, UkfError};
use crate::finite::{check_finite, check_finite_mat};
use crate::likelihood::nis_and_loglik;
use crate::model::{Manifold, MeasurementModel};
use crate::record::StepRecord;
use crate::sigma::SigmaWeights;
use crate::transform::{
    cross_covariance_from, cross_covariance_into, moments_in_place, moments_in_place_from,
    sym_update_into,
};

/// Sigma-point correction shared by the additive and augmented filters,
/// written into `rec` (the pending record), from the state deviations
/// `dx = 𝒳ᵢ ⊖ x⁻` and the measured points `ys` (overwritten by their
/// deviations `dz = 𝒴ᵢ ⊖ ŷ`):
/// `P_yy = Σ Wᶜ dz dzᵀ + add_noise`, `P_xy = Σ Wᶜ dx dzᵀ`, `K = P_xy P_yy⁻¹`,
/// `x⁺ = x⁻ ⊕ K (z ⊖ ŷ)`, `P⁺ = P⁻ − K P_yy Kᵀ`; `h_at` evaluates `h` at the
/// posterior mean for the residual. Prior fields and the noise fields are
/// the caller's.
///
/// Never inlined: once it wrote into the record, inlining it cost the
/// augmented step (31 points) 2,600 instructions and `adapt_loop`'s step
/// 730, against 46 for the call in the additive step (`cargo xtask
/// callgrind`, `docs/performance.md`).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(crate) fn correct<const N: usize, const M: usize, const S: usize, X, Z>(
    space: &X,
    zspace: &Z,
    x: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
    dx: &SMatrix<f64, N, S>,
    ys: &mut SMatrix<f64, M, S>,
    w: &SigmaWeights<S>,
    z: &SVector<f64, M>,
    add_noise: &SMatrix<f64, M, M>,
    factoring: (CholeskyPolicy, FactorOrder),
    h_at: impl Fn(&SVector<f64, N>) -> SVector<f64, M>,
    rec: &mut StepRecord<N, M>,
) -> Result<(), UkfError>
where
    X: Manifold<N> + ?Sized,
    Z: Manifold<M> + ?Sized,
{
    // Every matrix of the record is computed where it is kept (the record
    // is the pending one, so a failure below leaves the filter as it was).
    let ym = moments_in_place(ys, w, zspace, &mut rec.measurement_spread);
    cross_covariance_into(dx, ys, w, &mut rec.cross_cov);
    gain_and_posterior(space, zspace, x, p, ym, z, add_noise, factoring, h_at, rec)
}

/// [`correct`] for a measurement model that selects state components
/// ([`MeasurementModel::SELECTS`](crate::MeasurementModel::SELECTS) is
/// `Some(rows)`: `h(x) = [x[r₀], …, x[r_{m−1}]]`), with the moments the
/// sigma points of `N(x⁻, P⁻)` give in exact arithmetic, taken in closed
/// form: `ŷ = h(x⁻)`, `P_xy = P⁻[:, rows]`, `Σ Wᶜ dz dzᵀ = P⁻[rows, rows]`
/// (eq 18 without its points: no factor of `P⁻`, no points, no `h` at
/// them). The rest is [`correct`]'s.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(crate) fn correct_selected<const N: usize, const M: usize, X, Z>(
    space: &X,
    zspace: &Z,
    rows: &[usize; M],
    x: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
    z: &SVector<f64, M>,
    add_noise: &SMatrix<f64, M, M>,
    factoring: (CholeskyPolicy, FactorOrder),
    h_at: impl Fn(&SVector<f64, N>) -> SVector<f64, M>,
    rec: &mut StepRecord<N, M>,
) -> Result<(), UkfError>
where
    X: Manifold<N> + ?Sized,
    Z: Manifold<M> + ?Sized,
{
    let ym = h_at(x);
    check_finite(&ym, Quantity::MeasurementModelOutput)?;
    let (pv, cv, sv) = (
        p.as_slice(),
        rec.cross_cov.as_mut_slice(),
        rec.measurement_spread.as_mut_slice(),
    );
    for (k, &r) in rows.iter().enumerate() {
        // Rows below N: checked when the filter's update is compiled.
        let col = &pv[r * N..(r + 1) * N];
        cv[k * N..(k + 1) * N].copy_from_slice(col);
        for (a, &ra) in rows.iter().enumerate() {
            sv[k * M + a] = col[ra];
        }
    }
    gain_and_posterior(space, zspace, x, p, ym, z, add_noise, factoring, h_at, rec)
}

/// [`correct`] for a measurement model whose leading rows select state
/// components ([`MeasurementModel::SELECTS_LEADING`] names `rows`, `L` of
/// them), on points drawn afresh from `N(x⁻, P⁻)`: the other rows' spread
/// and cross covariance from the points, the leading rows' in closed form
/// (the values the points give in exact arithmetic): `ŷ[k] = x⁻[rₖ]`,
/// `P_xy[:, k] = P⁻[:, rₖ]`, spread `P⁻[rₖ, rₗ]` between leading rows and
/// `P_xy[rₖ, j]` between leading row `k` and another row `j`. The rest is
/// [`correct`]'s.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(crate) fn correct_leading<
    const N: usize,
    const M: usize,
    const U: usize,
    const S: usize,
    X,
    H,
>(
    space: &X,
    h: &H,
    x: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
    dx: &SMatrix<f64, N, S>,
    ys: &mut SMatrix<f64, M, S>,
    w: &SigmaWeights<S>,
    (z, add_noise): (&SVector<f64, M>, &SMatrix<f64, M, M>),
    factoring: (CholeskyPolicy, FactorOrder),
    u: &SVector<f64, U>,
    rec: &mut StepRecord<N, M>,
) -> Result<(), UkfError>
where
    X: Manifold<N> + ?Sized,
    H: MeasurementModel<N, M, U> + ?Sized,
{
    const {
        assert!(
            crate::model::leading_within(H::SELECTS_LEADING, M, N),
            "MeasurementModel::SELECTS_LEADING names more rows than h has, or a row outside the state"
        );
    }
    let rows = H::SELECTS_LEADING;
    let first = rows.len();
    let mut ym = moments_in_place_from(ys, w, h, first, &mut rec.measurement_spread);
    cross_covariance_from(dx, ys, w, first, &mut rec.cross_cov);
    let (cc, sp) = (&mut rec.cross_cov, &mut rec.measurement_spread);
    for (k, &r) in rows.iter().enumerate() {
        ym[k] = x[r];
        cc.set_column(k, &p.column(r));
        for (l, &rl) in rows.iter().enumerate() {
            sp[(l, k)] = p[(rl, r)];
        }
        for j in first..M {
            let v = cc[(r, j)];
            (sp[(j, k)], sp[(k, j)]) = (v, v);
        }
    }
    gain_and_posterior(
        space,
        h,
        x,
        p,
        ym,
        z,
        add_noise,
        factoring,
        |x| h.measure(x, u),
        rec,
    )
}

/// The part of eq 18 after the moments (`rec.measurement_spread`,
/// `rec.cross_cov` and `ŷ` are in): `P_yy`, the gain, the posterior and
/// the scores, into `rec`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gain_and_posterior<const N: usize, const M: usize, X, Z>(
    space: &X,
    zspace: &Z,
    x: &SVector<f64, N>,
    p: &SMatrix<f64, N, N>,
    ym: SVector<f64, M>,
    z: &SVector<f64, M>,
    add_noise: &SMatrix<f64, M, M>,
    factoring: (CholeskyPolicy, FactorOrder),
    h_at: impl Fn(&SVector<f64, N>) -> SVector<f64, M>,
    rec: &mut StepRecord<N, M>,
) -> Result<(), UkfError>
where
    X: Manifold<N> + ?Sized,
    Z: Manifold<M> + ?Sized,
{
    // The spread is exactly symmetric; R is symmetric to 1e-9 (validated).
    symmetrized_sum_into(&rec.measurement_spread, add_noise, &mut rec.innovation_cov);
    let mut ly = SMatrix::zeros();
    let repair = factor_repairing_into(
        &mut rec.innovation_cov,
        factoring,
        Quantity::InnovationCovariance,
        &mut ly,
    )?;
    // The same solve either way. A gain of more than 32 entries (n = m = 6:
    // 288 bytes) would go into the record through a `memcpy` call, so it is
    // solved where it is kept, each column started from `P_xy`'s; a smaller
    // one is formed and stored (solved in the record, the n = 6, m = 3 step
    // took 34 more instructions).
    if N * M > 32 {
        llt_solve_right_into(&ly, &rec.cross_cov, &mut rec.gain);
    } else {
        rec.gain = llt_solve_right(&ly, &rec.cross_cov);
    }
    let nu = zspace.residual(z, &ym);
    let xp = space.add(x, &(rec.gain * nu));
    // P⁺ = P⁻ − K P_yy Kᵀ = P⁻ − P_xy Kᵀ, symmetric by construction.
    sym_update_into(p, &rec.cross_cov, &rec.gain, &mut rec.posterior_cov);
    check_finite(&xp, Quantity::State)?;
    check_finite_mat(&rec.posterior_cov, Quantity::StateCovariance)?;
    let zp = h_at(&xp);
    check_finite(&zp, Quantity::MeasurementModelOutput)?;
    let (nis, ll) = nis_and_loglik(&nu, &ly);
    rec.prior_mean = *x;
    rec.prior_cov = *p;
    rec.posterior_mean = xp;
    rec.predicted_measurement = ym;
    rec.innovation = nu;
    rec.residual = zspace.residual(z, &zp);
    rec.nis = nis;
    rec.log_likelihood = ll;
    rec.measured = true;
    rec.update_repair = repair;
    Ok(())
}
