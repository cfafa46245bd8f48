//! Geometric (maximum-likelihood) refinement: minimise the paper's eq. 5,
//! `Σ (|A(x − b)| − 1)²`, by Levenberg–Marquardt from the closed-form start.
//!
//! In the spirit of Vasconcelos et al. 2011: the algebraic fits weight points by their
//! distance in quadric space, the geometric residual weights them by the error in the
//! calibrated field itself. Written here rather than taken from a crate because it
//! accumulates `JᵀJ` and `Jᵀr` (at most 9×9) in one pass over the data: memory stays
//! constant for millions of samples and no N×9 Jacobian is ever formed.

use super::moments::{Ellipsoid, Frame};
use super::Model;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// How the refinement ended.
pub(crate) struct Refined {
    pub ellipsoid: Ellipsoid,
    pub converged: bool,
}

/// Number of free parameters of a model's calibration (offset + matrix).
pub(crate) fn parameter_count(model: Model) -> usize {
    match model {
        Model::Sphere => 4,
        Model::Axis => 6,
        Model::Ellipsoid | Model::Auto => 9,
    }
}

/// Parameter vector: offset, then the matrix entries the model frees.
fn pack(model: Model, e: &Ellipsoid) -> DVector<f64> {
    let a = &e.shape;
    let mut p = alloc::vec![e.centre.x, e.centre.y, e.centre.z];
    match model {
        Model::Sphere => p.push((a[(0, 0)] + a[(1, 1)] + a[(2, 2)]) / 3.0),
        Model::Axis => p.extend([a[(0, 0)], a[(1, 1)], a[(2, 2)]]),
        Model::Ellipsoid | Model::Auto => {
            p.extend([a[(0, 0)], a[(1, 1)], a[(2, 2)], a[(1, 2)], a[(0, 2)], a[(0, 1)]])
        }
    }
    DVector::from_vec(p)
}

fn unpack(model: Model, p: &DVector<f64>) -> Ellipsoid {
    let centre = Vector3::new(p[0], p[1], p[2]);
    let shape = match model {
        Model::Sphere => Matrix3::identity() * p[3],
        Model::Axis => Matrix3::from_diagonal(&Vector3::new(p[3], p[4], p[5])),
        Model::Ellipsoid | Model::Auto => Matrix3::new(p[3], p[8], p[7], p[8], p[4], p[6], p[7], p[6], p[5]),
    };
    Ellipsoid { centre, shape }
}

/// Sum of squared geometric residuals `Σ (|A(x − b)| − 1)²`.
pub(crate) fn cost(points: &Frame<'_>, e: &Ellipsoid) -> f64 {
    points.points().map(|x| (e.shape * (x - e.centre)).norm() - 1.0).map(|r| r * r).sum()
}

/// One pass: `JᵀJ`, `Jᵀr` and the cost at `e`.
pub(crate) fn normal_equations(
    model: Model,
    points: &Frame<'_>,
    e: &Ellipsoid,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    // ∂r/∂b = −A ŷ (A symmetric); ∂r/∂A_ij = ŷ_i d_j, summed over the entries a parameter sets.
    match model {
        Model::Sphere => accumulate::<4>(points, e, |y, d, row| row[3] = y.dot(d)),
        Model::Axis => accumulate::<6>(points, e, |y, d, row| {
            for i in 0..3 {
                row[3 + i] = y[i] * d[i];
            }
        }),
        Model::Ellipsoid | Model::Auto => accumulate::<9>(points, e, |y, d, row| {
            for i in 0..3 {
                row[3 + i] = y[i] * d[i];
            }
            row[6] = y[1] * d[2] + y[2] * d[1];
            row[7] = y[0] * d[2] + y[2] * d[0];
            row[8] = y[0] * d[1] + y[1] * d[0];
        }),
    }
}

/// The pass itself, for `N` parameters: fixed sizes so that the compiler unrolls it, as
/// this loop is the whole cost of the refinement.
fn accumulate<const N: usize>(
    points: &Frame<'_>,
    e: &Ellipsoid,
    matrix_part: impl Fn(&Vector3<f64>, &Vector3<f64>, &mut [f64; N]),
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let mut jtj = [[0.0f64; N]; N];
    let mut jtr = [0.0f64; N];
    let mut row = [0.0f64; N];
    let mut cost = 0.0;
    for x in points.points() {
        let d = x - e.centre;
        let y = e.shape * d;
        let norm = y.norm();
        if !(norm > 0.0) {
            continue;
        }
        let r = norm - 1.0;
        let yhat = y / norm;
        let db = -(e.shape * yhat);
        row[0] = db.x;
        row[1] = db.y;
        row[2] = db.z;
        matrix_part(&yhat, &d, &mut row);
        for i in 0..N {
            jtr[i] += row[i] * r;
            for j in i..N {
                jtj[i][j] += row[i] * row[j];
            }
        }
        cost += r * r;
    }
    let jtj = DMatrix::from_fn(N, N, |i, j| if i <= j { jtj[i][j] } else { jtj[j][i] });
    let jtr = DVector::from_fn(N, |i, _| jtr[i]);
    (jtj, jtr, cost)
}

/// Levenberg–Marquardt with Marquardt's diagonal scaling. Stops early, unconverged,
/// as soon as `give_up` holds for an accepted iterate (a runaway needs no more work).
pub(crate) fn refine(
    model: Model,
    points: &Frame<'_>,
    start: &Ellipsoid,
    give_up: impl Fn(&Ellipsoid) -> bool,
) -> Refined {
    const MAX_ITERATIONS: usize = 100;
    let mut p = pack(model, start);
    let mut current = unpack(model, &p);
    let (mut jtj, mut jtr, mut f) = normal_equations(model, points, &current);
    let mut lambda = 1e-3;
    let mut converged = false;
    for _ in 0..MAX_ITERATIONS {
        let mut damped = jtj.clone();
        for i in 0..damped.nrows() {
            damped[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&(-&jtr))) else {
            lambda *= 10.0;
            continue;
        };
        let candidate_p = &p + &step;
        let candidate = unpack(model, &candidate_p);
        let (cjtj, cjtr, cf) = normal_equations(model, points, &candidate);
        if cf.is_finite() && cf <= f {
            let small_step = step.norm() <= 1e-12 * (1.0 + p.norm());
            // Gains below 1e-12 of the cost are rounding, not progress.
            let small_gain = f - cf <= 1e-12 * f.max(f64::MIN_POSITIVE);
            p = candidate_p;
            current = candidate;
            (jtj, jtr, f) = (cjtj, cjtr, cf);
            lambda = (lambda / 3.0).max(1e-12);
            if give_up(&current) {
                break;
            }
            if small_step || small_gain {
                converged = true;
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e12 {
                // No descent direction left: the start is a minimum to working precision.
                converged = true;
                break;
            }
        }
    }
    // The matrix must stay symmetric positive definite; a sign flip of A is the same
    // ellipsoid, so take the positive root.
    let shape = crate::math::sym_pow(&(current.shape * current.shape), 0.5);
    match shape {
        Some(shape) => Refined { ellipsoid: Ellipsoid { centre: current.centre, shape }, converged },
        None => Refined { ellipsoid: *start, converged: false },
    }
}
