//! Geometric (maximum-likelihood) refinement: minimise the paper's eq. 5,
//! `Σ (|A(x − b)| − 1)²`, by Levenberg–Marquardt from the closed-form start.
//!
//! In the spirit of Vasconcelos et al. 2011: the algebraic fits weight points by their
//! distance in quadric space, the geometric residual weights them by the error in the
//! calibrated field itself. Written here rather than taken from a crate because it
//! accumulates `JᵀJ` and `Jᵀr` (at most 9×9) in one pass over the data: memory stays
//! constant for millions of samples and no N×9 Jacobian is ever formed. Every size is
//! fixed at compile time (one instance per model), so a pass allocates nothing and the
//! compiler unrolls it: on a 200-sample window the passes are most of the work.

use super::debias::RegressionSums;
use super::moments::{Ellipsoid, Frame};
use super::Model;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// How the refinement ended.
pub(crate) struct Refined {
    pub ellipsoid: Ellipsoid,
    pub converged: bool,
    /// The nine-parameter model's last pass, at the last iterate evaluated: the
    /// information matrix the judgement needs, so it need not make that pass again.
    pub last_pass: Option<NormalEquations<9>>,
    /// Where the noise correction starts (`debias`), when the refinement was asked for it.
    pub correction_start: Option<CorrectionStart>,
}

/// The refinement's last pass as the noise correction's first (see [`debias`]): the
/// iterate it was made at, and the per-axis noise regression's unweighted sums there,
/// summed in that pass. The iterate is within the converged step of the optimum (10⁻⁷
/// of the field from the closed form, 10⁻³ of the subset's statistical error when
/// polishing), and the correction's Gauss–Newton step from it takes that step too.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CorrectionStart {
    at: Ellipsoid,
    equations: NormalEquations<9>,
    regression: RegressionSums,
}

/// What a generic iteration ends with: the result, and the last pass with the iterate it
/// was made at and its extra sums.
struct Ended<const N: usize, S> {
    ellipsoid: Ellipsoid,
    converged: bool,
    last_pass: NormalEquations<N>,
    at: Ellipsoid,
    extra: S,
}

/// Number of free parameters of a model's calibration (offset + matrix).
pub(crate) fn parameter_count(model: Model) -> usize {
    match model {
        Model::Sphere => 4,
        Model::Axis => 6,
        Model::Ellipsoid | Model::Auto => 9,
    }
}

/// A model's parameters: the offset, then the matrix entries the model frees.
trait Parameters<const N: usize> {
    fn pack(e: &Ellipsoid) -> SVector<f64, N>;
    fn unpack(p: &SVector<f64, N>) -> Ellipsoid;
    /// `∂r/∂(matrix entries)` into `row[3..]`, from `ŷ = y/|y|` and `d = x − b`:
    /// `∂r/∂A_ij = ŷ_i d_j`, summed over the entries a parameter sets.
    fn matrix_part(y: &Vector3<f64>, d: &Vector3<f64>, row: &mut [f64; N]);
}

struct Sphere;
struct Axis;
struct General;

impl Parameters<4> for Sphere {
    fn pack(e: &Ellipsoid) -> SVector<f64, 4> {
        let a = &e.shape;
        SVector::from([e.centre.x, e.centre.y, e.centre.z, (a[(0, 0)] + a[(1, 1)] + a[(2, 2)]) / 3.0])
    }
    fn unpack(p: &SVector<f64, 4>) -> Ellipsoid {
        Ellipsoid { centre: Vector3::new(p[0], p[1], p[2]), shape: Matrix3::identity() * p[3] }
    }
    fn matrix_part(y: &Vector3<f64>, d: &Vector3<f64>, row: &mut [f64; 4]) {
        row[3] = y.dot(d);
    }
}

impl Parameters<6> for Axis {
    fn pack(e: &Ellipsoid) -> SVector<f64, 6> {
        let a = &e.shape;
        SVector::from([e.centre.x, e.centre.y, e.centre.z, a[(0, 0)], a[(1, 1)], a[(2, 2)]])
    }
    fn unpack(p: &SVector<f64, 6>) -> Ellipsoid {
        Ellipsoid {
            centre: Vector3::new(p[0], p[1], p[2]),
            shape: Matrix3::from_diagonal(&Vector3::new(p[3], p[4], p[5])),
        }
    }
    fn matrix_part(y: &Vector3<f64>, d: &Vector3<f64>, row: &mut [f64; 6]) {
        for i in 0..3 {
            row[3 + i] = y[i] * d[i];
        }
    }
}

impl Parameters<9> for General {
    fn pack(e: &Ellipsoid) -> SVector<f64, 9> {
        let a = &e.shape;
        SVector::from([
            e.centre.x,
            e.centre.y,
            e.centre.z,
            a[(0, 0)],
            a[(1, 1)],
            a[(2, 2)],
            a[(1, 2)],
            a[(0, 2)],
            a[(0, 1)],
        ])
    }
    fn unpack(p: &SVector<f64, 9>) -> Ellipsoid {
        Ellipsoid {
            centre: Vector3::new(p[0], p[1], p[2]),
            shape: Matrix3::new(p[3], p[8], p[7], p[8], p[4], p[6], p[7], p[6], p[5]),
        }
    }
    fn matrix_part(y: &Vector3<f64>, d: &Vector3<f64>, row: &mut [f64; 9]) {
        for i in 0..3 {
            row[3 + i] = y[i] * d[i];
        }
        row[6] = y[1] * d[2] + y[2] * d[1];
        row[7] = y[0] * d[2] + y[2] * d[0];
        row[8] = y[0] * d[1] + y[1] * d[0];
    }
}

/// Sum of squared geometric residuals `Σ (|A(x − b)| − 1)²`.
pub(crate) fn cost(points: &Frame<'_>, e: &Ellipsoid) -> f64 {
    points.points().map(|x| (e.shape * (x - e.centre)).norm() - 1.0).map(|r| r * r).sum()
}

/// What one pass over the data gives: `JᵀJ`, `Jᵀr`, the cost `Σ r²` and `Σ r`, and
/// what the judgement's prediction needs of the residual's order in time: the scores of
/// runs of [`CLUSTER`] and of [`LONG_CLUSTER`] consecutive samples (`s_g = Σ_g Jᵢᵀrᵢ`,
/// `t_g = Σ_g Jᵢᵀ`) as the sums `Σ s sᵀ`, `Σ (s tᵀ + t sᵀ)`, `Σ t tᵀ`, so that the scores
/// of any constant shift of the residual follow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NormalEquations<const N: usize> {
    pub jtj: SMatrix<f64, N, N>,
    pub jtr: SVector<f64, N>,
    pub cost: f64,
    pub sum: f64,
    pub scores: Scores<N>,
    pub long_scores: Scores<N>,
}

/// Sums of outer products of per-cluster scores (see [`NormalEquations`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Scores<const N: usize> {
    pub ss: SMatrix<f64, N, N>,
    pub st: SMatrix<f64, N, N>,
    pub tt: SMatrix<f64, N, N>,
}

/// Consecutive samples per cluster of the scores: three blocks. The residuals of the
/// bundled real recordings are correlated over tens of samples (lag-1 autocorrelation
/// 0.6–0.94); clusters of 10–50 gave the same ranking of real windows within 0.01, while 1
/// (no clustering) and 100 did worse (docs/evaluation.md).
pub(crate) const CLUSTER: usize = 3 * BLOCK;

/// Consecutive samples per long cluster: four clusters. A run of 24 holds only part of
/// a long correlation: of AR(1) noise with ρ = 0.9 (a correlation time of 19 samples) it
/// sees 64 % of the variance of a sum, a run of 96 sees 90 %, and the prediction takes
/// the larger of the two (`information.rs`).
pub(crate) const LONG_CLUSTER: usize = 4 * CLUSTER;

/// The normal equations of the nine-parameter model (offset and symmetric matrix) at `e`.
pub(crate) fn ellipsoid_normal_equations(points: &Frame<'_>, e: &Ellipsoid) -> NormalEquations<9> {
    accumulate::<General, 9, _>(points, e, Unweighted)
}

/// Per-sample weights of the cost `Σ wᵢ rᵢ²`: every sample counts once, or as a slice
/// says (the robust M-estimator's). The unweighted case folds to the plain pass.
pub(crate) trait Weights: Copy + Send + Sync {
    fn at(&self, i: usize) -> f64;
    /// The weights of the points from the `first`-th on.
    fn from(self, first: usize) -> Self;
}

#[derive(Clone, Copy)]
pub(crate) struct Unweighted;

impl Weights for Unweighted {
    #[inline(always)]
    fn at(&self, _: usize) -> f64 {
        1.0
    }
    fn from(self, _: usize) -> Self {
        self
    }
}

impl Weights for &[f64] {
    #[inline(always)]
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
    fn from(self, first: usize) -> Self {
        &self[first.min(self.len())..]
    }
}

/// Points per block of [`accumulate`].
const BLOCK: usize = 8;

/// One pass: `∂r/∂b = −A ŷ` (A symmetric), the matrix part from the model.
///
/// The Jacobian rows of [`BLOCK`] points at a time are gathered column by column and
/// `JᵀJ` takes them as 45 short dot products: a rank-one update per point keeps 54
/// accumulators live, more than the registers hold, and spends its time storing and
/// reloading them (the information-based prediction of 200 samples, one such pass and a
/// 9×9 inverse, took 6.4 µs that way and takes 5.2 µs blocked, best of five runs).
fn accumulate<P: Parameters<N>, const N: usize, W: Weights>(
    points: &Frame<'_>,
    e: &Ellipsoid,
    weights: W,
) -> NormalEquations<N> {
    accumulate_with::<P, N, W, Nothing>(points, e, weights, &Nothing).0
}

/// What a pass may sum besides the normal equations, per point with `|y| > 0` (from its
/// `d = x − b`, `y = A d` and `|y|`), so that the noise correction's sums
/// (`debias.rs`) need no pass of their own: each is a pass over every sample, and on a
/// million samples a pass is 10–30 ms.
pub(crate) trait Extra: Sync {
    type Sum: Send;
    fn zero(&self) -> Self::Sum;
    fn add(&self, sum: &mut Self::Sum, d: &Vector3<f64>, y: &Vector3<f64>, norm: f64);
    fn merge(&self, a: Self::Sum, b: Self::Sum) -> Self::Sum;
}

/// No extra sum: the plain pass.
pub(crate) struct Nothing;

impl Extra for Nothing {
    type Sum = ();
    #[inline(always)]
    fn zero(&self) {}
    #[inline(always)]
    fn add(&self, _: &mut (), _: &Vector3<f64>, _: &Vector3<f64>, _: f64) {}
    fn merge(&self, _: (), _: ()) {}
}

/// [`accumulate`] with `extra` summed in the same pass.
fn accumulate_with<P: Parameters<N>, const N: usize, W: Weights, X: Extra>(
    points: &Frame<'_>,
    e: &Ellipsoid,
    weights: W,
    extra: &X,
) -> (NormalEquations<N>, X::Sum) {
    // A large frame in chunks, on every core (the clusters of the scores restart at each
    // chunk); a small one in one loop.
    points
        .fold_chunks_at(
            |part, first| accumulate_part::<P, N, W, X>(part, e, weights.from(first), extra),
            |a, b| (add(a.0, b.0), extra.merge(a.1, b.1)),
        )
        .unwrap_or_else(|| accumulate_part::<P, N, W, X>(points, e, weights, extra))
}

/// `extra` alone over the points at `e`, in the chunks [`accumulate_with`] takes (so that
/// its sums are the same to the last bit).
pub(crate) fn fold_extra<X: Extra>(points: &Frame<'_>, e: &Ellipsoid, extra: &X) -> X::Sum {
    let part = |part: &Frame<'_>| {
        let mut sum = extra.zero();
        for x in part.points() {
            let d = x - e.centre;
            let y = e.shape * d;
            let norm = y.norm();
            if norm > 0.0 {
                extra.add(&mut sum, &d, &y, norm);
            }
        }
        sum
    };
    points.fold_chunks(part, |a, b| extra.merge(a, b)).unwrap_or_else(|| part(points))
}

fn add<const N: usize>(a: NormalEquations<N>, b: NormalEquations<N>) -> NormalEquations<N> {
    NormalEquations {
        jtj: a.jtj + b.jtj,
        jtr: a.jtr + b.jtr,
        cost: a.cost + b.cost,
        sum: a.sum + b.sum,
        scores: a.scores.add(&b.scores),
        long_scores: a.long_scores.add(&b.long_scores),
    }
}

impl<const N: usize> Scores<N> {
    fn add(&self, b: &Self) -> Self {
        Scores { ss: self.ss + b.ss, st: self.st + b.st, tt: self.tt + b.tt }
    }
}

fn accumulate_part<P: Parameters<N>, const N: usize, W: Weights, X: Extra>(
    points: &Frame<'_>,
    e: &Ellipsoid,
    weights: W,
    extra: &X,
) -> (NormalEquations<N>, X::Sum) {
    let mut extra_sum = extra.zero();
    let mut jtj = [[0.0f64; N]; N];
    let mut jtr = [0.0f64; N];
    let mut cost = 0.0;
    let mut sum = 0.0;
    // columns[i][k]: entry i of point k's row; a point with |y| = 0 keeps a zero row.
    let mut columns = [[0.0f64; BLOCK]; N];
    let mut residuals = [0.0f64; BLOCK];
    let mut row = [0.0f64; N];
    let mut fill = 0;
    // The current cluster's scores, and the blocks it holds.
    let mut cluster = Cluster::<N>::default();
    let mut flush = |columns: &[[f64; BLOCK]; N],
                     residuals: &[f64; BLOCK],
                     jtj: &mut [[f64; N]; N],
                     cluster: &mut Cluster<N>| {
        for i in 0..N {
            let score = dot(&columns[i], residuals);
            jtr[i] += score;
            cluster.s[i] += score;
            cluster.t[i] += columns[i].iter().sum::<f64>();
            for j in i..N {
                jtj[i][j] += dot(&columns[i], &columns[j]);
            }
        }
        cluster.blocks += 1;
    };
    for (k, x) in points.points().enumerate() {
        let d = x - e.centre;
        let y = e.shape * d;
        let norm = y.norm();
        let w = weights.at(k);
        if norm > 0.0 && w > 0.0 {
            extra.add(&mut extra_sum, &d, &y, norm);
            // Row and residual scaled by √w: JᵀWJ and JᵀWr as plain sums.
            let root = if w == 1.0 { 1.0 } else { crate::math::sqrt(w) };
            let r = (norm - 1.0) * root;
            let yhat = y / norm;
            let db = -(e.shape * yhat) * root;
            row[0] = db.x;
            row[1] = db.y;
            row[2] = db.z;
            P::matrix_part(&(yhat * root), &d, &mut row);
            for i in 0..N {
                columns[i][fill] = row[i];
            }
            residuals[fill] = r;
            cost += r * r;
            sum += r * root;
            fill += 1;
            if fill == BLOCK {
                flush(&columns, &residuals, &mut jtj, &mut cluster);
                fill = 0;
                if cluster.blocks * BLOCK == CLUSTER {
                    cluster.close();
                }
            }
        }
    }
    if fill > 0 {
        for column in columns.iter_mut() {
            column[fill..].fill(0.0);
        }
        residuals[fill..].fill(0.0);
        flush(&columns, &residuals, &mut jtj, &mut cluster);
    }
    cluster.close();
    cluster.long.close();
    let equations = NormalEquations {
        jtj: symmetric(&jtj),
        jtr: SVector::from(jtr),
        cost,
        sum,
        scores: cluster.sums.scores(),
        long_scores: cluster.long.sums.scores(),
    };
    (equations, extra_sum)
}

fn symmetric<const N: usize>(m: &[[f64; N]; N]) -> SMatrix<f64, N, N> {
    SMatrix::from_fn(|i, j| if i <= j { m[i][j] } else { m[j][i] })
}

/// The scores of the cluster being filled, and the sums over the clusters closed; and
/// the same for the long cluster the closed clusters fill.
struct Cluster<const N: usize> {
    s: [f64; N],
    t: [f64; N],
    blocks: usize,
    sums: Sums<N>,
    long: LongCluster<N>,
}

struct LongCluster<const N: usize> {
    s: [f64; N],
    t: [f64; N],
    clusters: usize,
    sums: Sums<N>,
}

impl<const N: usize> Default for Cluster<N> {
    fn default() -> Self {
        Cluster { s: [0.0; N], t: [0.0; N], blocks: 0, sums: Sums::default(), long: LongCluster::default() }
    }
}

impl<const N: usize> Default for LongCluster<N> {
    fn default() -> Self {
        LongCluster { s: [0.0; N], t: [0.0; N], clusters: 0, sums: Sums::default() }
    }
}

/// Upper triangles of `Σ s sᵀ`, `Σ (s tᵀ + t sᵀ)`, `Σ t tᵀ`.
struct Sums<const N: usize> {
    ss: [[f64; N]; N],
    st: [[f64; N]; N],
    tt: [[f64; N]; N],
}

impl<const N: usize> Default for Sums<N> {
    fn default() -> Self {
        Sums { ss: [[0.0; N]; N], st: [[0.0; N]; N], tt: [[0.0; N]; N] }
    }
}

impl<const N: usize> Sums<N> {
    fn add(&mut self, s: &[f64; N], t: &[f64; N]) {
        for i in 0..N {
            for j in i..N {
                self.ss[i][j] += s[i] * s[j];
                self.st[i][j] += s[i] * t[j] + t[i] * s[j];
                self.tt[i][j] += t[i] * t[j];
            }
        }
    }

    fn scores(&self) -> Scores<N> {
        Scores { ss: symmetric(&self.ss), st: symmetric(&self.st), tt: symmetric(&self.tt) }
    }
}

impl<const N: usize> Cluster<N> {
    /// Add the filled cluster's outer products and start the next; the long cluster
    /// takes its scores.
    fn close(&mut self) {
        if self.blocks == 0 {
            return;
        }
        self.sums.add(&self.s, &self.t);
        for i in 0..N {
            self.long.s[i] += self.s[i];
            self.long.t[i] += self.t[i];
        }
        self.long.clusters += 1;
        if self.long.clusters * CLUSTER == LONG_CLUSTER {
            self.long.close();
        }
        self.s = [0.0; N];
        self.t = [0.0; N];
        self.blocks = 0;
    }
}

impl<const N: usize> LongCluster<N> {
    fn close(&mut self) {
        if self.clusters == 0 {
            return;
        }
        self.sums.add(&self.s, &self.t);
        self.s = [0.0; N];
        self.t = [0.0; N];
        self.clusters = 0;
    }
}

#[inline(always)]
fn dot(a: &[f64; BLOCK], b: &[f64; BLOCK]) -> f64 {
    let mut s = [0.0f64; 2];
    for k in (0..BLOCK).step_by(2) {
        s[0] += a[k] * b[k];
        s[1] += a[k + 1] * b[k + 1];
    }
    s[0] + s[1]
}

/// How long a refinement may run, and the relative step below which it has converged
/// (a step that small is taken without the pass that would evaluate it).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Budget {
    pub iterations: usize,
    pub step_tolerance: f64,
}

impl Budget {
    /// From the closed form. Gauss–Newton converges linearly here, at a rate of about
    /// the noise level (the residuals are not zero): steps of 1e-4, 1e-7 and 1e-10 of the
    /// field are typical. A step below 1e-7 cannot run away (second-order in the cost);
    /// what remains after it is about the noise level times it, far below the statistical
    /// error of any fit (σ/√N ≥ 1e-6 for a million samples at σ = 0.1 %).
    pub const FROM_CLOSED_FORM: Budget = Budget { iterations: 100, step_tolerance: 1e-7 };
    /// From a subset's optimum to every sample's: the step is about the subset's
    /// statistical error (≈1e-4 of the field), and what remains after it is that times
    /// the noise level, below the full data's own statistical error. One iteration: a
    /// larger step means the subset misled, and the caller decides what follows.
    pub const POLISH: Budget = Budget { iterations: 1, step_tolerance: 1e-3 };
}

/// Refine `start` for `model` within `budget` (each iteration a pass over `points`).
/// Stops early, unconverged, as soon as `give_up` holds for an accepted iterate (a
/// runaway needs no more work).
pub(crate) fn refine(
    model: Model,
    points: &Frame<'_>,
    start: &Ellipsoid,
    budget: Budget,
    give_up: impl Fn(&Ellipsoid) -> bool,
) -> Refined {
    refine_weighted(model, points, start, budget, give_up, Unweighted, false)
}

/// [`refine`] of the weighted cost `Σ wᵢ rᵢ²` (the robust M-estimator's steps); with
/// `for_correction`, its passes of the nine-parameter model also sum what the noise
/// correction's first pass would ([`CorrectionStart`]): one pass over every sample fewer.
pub(crate) fn refine_weighted<W: Weights>(
    model: Model,
    points: &Frame<'_>,
    start: &Ellipsoid,
    budget: Budget,
    give_up: impl Fn(&Ellipsoid) -> bool,
    weights: W,
    for_correction: bool,
) -> Refined {
    let (ellipsoid, converged, last_pass, correction_start) = match model {
        Model::Sphere => {
            let e =
                levenberg_marquardt::<Sphere, 4, W, _>(points, start, budget, give_up, weights, |_| Nothing);
            (e.ellipsoid, e.converged, None, None)
        }
        Model::Axis => {
            let e =
                levenberg_marquardt::<Axis, 6, W, _>(points, start, budget, give_up, weights, |_| Nothing);
            (e.ellipsoid, e.converged, None, None)
        }
        Model::Ellipsoid | Model::Auto if for_correction => {
            let e = levenberg_marquardt::<General, 9, W, _>(points, start, budget, give_up, weights, |e| {
                super::debias::Regression::new(e, None)
            });
            let start = CorrectionStart { at: e.at, equations: e.last_pass, regression: e.extra };
            (e.ellipsoid, e.converged, Some(e.last_pass), Some(start))
        }
        Model::Ellipsoid | Model::Auto => {
            let e =
                levenberg_marquardt::<General, 9, W, _>(points, start, budget, give_up, weights, |_| Nothing);
            (e.ellipsoid, e.converged, Some(e.last_pass), None)
        }
    };
    // The matrix must stay symmetric positive definite; a sign flip of A is the same
    // ellipsoid, so take the positive root (A itself when it is positive definite, as it
    // nearly always is: a Cholesky factorisation tells, at a fraction of the root's cost).
    if ellipsoid.shape.cholesky().is_some() {
        return Refined { ellipsoid, converged, last_pass, correction_start };
    }
    match crate::math::sym_pow(&(ellipsoid.shape * ellipsoid.shape), 0.5) {
        Some(shape) => Refined {
            ellipsoid: Ellipsoid { centre: ellipsoid.centre, shape },
            converged,
            last_pass,
            // The last pass was made on the other side of the sign flip.
            correction_start: None,
        },
        None => Refined { ellipsoid: *start, converged: false, last_pass: None, correction_start: None },
    }
}

/// Levenberg–Marquardt with Marquardt's diagonal scaling and Nielsen's damping update
/// (H. B. Nielsen, "Damping parameter in Marquardt's method", 1999): after a step the
/// damping follows the ratio of the gain to the gain the model predicted, and repeated
/// failures raise it ever faster. Replacing the fixed ÷3 / ×4 rule cut the passes of
/// `magfit evaluate --windows 2000 --seed 2` from 16 843 to 12 164, and of 15 windows of
/// a simulated walk from 231 to 160, with the same judgement quality.
fn levenberg_marquardt<P: Parameters<N>, const N: usize, W: Weights, X: Extra>(
    points: &Frame<'_>,
    start: &Ellipsoid,
    budget: Budget,
    give_up: impl Fn(&Ellipsoid) -> bool,
    weights: W,
    extra: impl Fn(&Ellipsoid) -> X,
) -> Ended<N, X::Sum> {
    let mut p = P::pack(start);
    let mut current = P::unpack(&p);
    let (mut at, mut sum) = accumulate_with::<P, N, W, X>(points, &current, weights, &extra(&current));
    let mut lambda = 1e-3;
    let mut nu = 2.0;
    for _ in 0..budget.iterations {
        let mut damped = at.jtj;
        for i in 0..N {
            damped[(i, i)] += lambda * at.jtj[(i, i)].max(1e-12);
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&(-at.jtr))) else {
            lambda *= 10.0;
            continue;
        };
        if step.norm() <= budget.step_tolerance * (1.0 + p.norm()) {
            return Ended {
                ellipsoid: P::unpack(&(p + step)),
                converged: true,
                last_pass: at,
                at: current,
                extra: sum,
            };
        }
        let candidate_p = p + step;
        let candidate = P::unpack(&candidate_p);
        let (next, next_sum) = accumulate_with::<P, N, W, X>(points, &candidate, weights, &extra(&candidate));
        if next.cost.is_finite() && next.cost <= at.cost {
            // Gains below 1e-12 of the cost are rounding, not progress.
            let small_gain = at.cost - next.cost <= 1e-12 * at.cost.max(f64::MIN_POSITIVE);
            // Nielsen's update: the damping follows how well the model predicted the gain.
            let mut scaled = 0.0;
            for i in 0..N {
                scaled += step[i] * step[i] * at.jtj[(i, i)].max(1e-12);
            }
            let predicted = lambda * scaled - step.dot(&at.jtr);
            let rho = (at.cost - next.cost) / predicted.max(f64::MIN_POSITIVE);
            let t = 2.0 * rho - 1.0;
            lambda = (lambda * (1.0 / 3.0f64).max(1.0 - t * t * t)).max(1e-12);
            nu = 2.0;
            p = candidate_p;
            current = candidate;
            at = next;
            sum = next_sum;
            if give_up(&current) {
                return Ended {
                    ellipsoid: current,
                    converged: false,
                    last_pass: at,
                    at: current,
                    extra: sum,
                };
            }
            if small_gain {
                return Ended { ellipsoid: current, converged: true, last_pass: at, at: current, extra: sum };
            }
        } else {
            lambda *= nu;
            nu *= 2.0;
            if lambda > 1e12 {
                // No descent direction left: the start is a minimum to working precision.
                return Ended { ellipsoid: current, converged: true, last_pass: at, at: current, extra: sum };
            }
        }
    }
    Ended { ellipsoid: current, converged: false, last_pass: at, at: current, extra: sum }
}

/// The geometric fit's noise bias, removed: what [`debias`] returns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Debiased {
    /// The corrected ellipsoid.
    pub ellipsoid: Ellipsoid,
    /// The noise variance of each axis in the frame's units, from the residual.
    pub noise_variance: Vector3<f64>,
    /// The mean of the magnitude's bias `βᵢ` over the samples (frame units, field 1).
    pub magnitude_bias: f64,
}

/// The first-order noise bias of the geometric fit, removed (`debias.rs` has the
/// derivation): the corrected estimating equation `Σ (Jᵢᵀ rᵢ − cᵢ(θ)) = 0` solved by
/// Gauss–Newton from the optimum `e` of `Σ (|A(x − b)| − 1)²`,
/// `θ' = θ + (JᵀJ)⁻¹ (Σ cᵢ − Jᵀr)` with `JᵀJ`, `Jᵀr` and `cᵢ = E[Jᵢ rᵢ]` (to order `Σ`)
/// at each step's `θ`, and each axis's noise variance from the residual at the optimum.
/// `None` when `JᵀJ` is singular.
pub(crate) fn debias(
    model: Model,
    points: &Frame<'_>,
    e: &Ellipsoid,
    start: Option<&CorrectionStart>,
) -> Option<Debiased> {
    match model {
        Model::Sphere => debias_for::<Sphere, 4>(points, e, None),
        Model::Axis => debias_for::<Axis, 6>(points, e, None),
        Model::Ellipsoid | Model::Auto => {
            debias_for::<General, 9>(points, e, start.map(|s| (s.at, s.equations, s.regression)))
        }
    }
}

/// Steps after the first, at most. One step, `cᵢ` at the optimum only, leaves what `cᵢ`
/// changes between the optimum and the corrected fit: on a 60° band at σ 8 % of the field
/// and 100 000 samples the fit was 1.37 % off (predicting 0.97 %), with three more 0.24 %.
const DEBIAS_ROUNDS: usize = 8;

/// The steps stop once the next is expected below this (in the frame's units, about the
/// field's): they shrink geometrically, each by the ratio of the last two (10⁻³ of the one
/// before on the bundled recordings, 0.03–0.04 on the QMC5883L's 6 % noise), and a step of
/// 10⁻⁹ of the field is far below any calibration's statistical error. Each step is a pass
/// over every sample.
const DEBIAS_STOP: f64 = 1e-9;

/// Above this many samples the second step is estimated on an even selection of about
/// this many (see [`debias_for`]).
const DEBIAS_SUBSET: usize = super::REFINE_SAMPLES;

/// An estimated second step below this (frame units, about the field's) is taken as the
/// last: a tenth of the tolerance a faster result is held to (1e-6 of the field, docs/
/// performance.md), where the steps after it are smaller still.
const DEBIAS_SMALL_STEP: f64 = 1e-7;

/// `from`: the pass at the optimum's neighbour the refinement ended with (its iterate,
/// normal equations and unweighted regression sums), when it made one; else the first
/// pass is made here, at `e`.
fn debias_for<P: Parameters<N>, const N: usize>(
    points: &Frame<'_>,
    e: &Ellipsoid,
    from: Option<(Ellipsoid, NormalEquations<N>, RegressionSums)>,
) -> Option<Debiased> {
    let n = points.len() as f64;
    if points.len() <= N + 1 {
        return None;
    }
    // The optimum's normal equations and the per-axis regression's first sums, one pass.
    let (e, at, first) = match from {
        Some(from) => from,
        None => {
            let (at, first) = accumulate_with::<P, N, Unweighted, _>(
                points,
                e,
                Unweighted,
                &super::debias::Regression::new(e, None),
            );
            (*e, at, first)
        }
    };
    // Σ |Aŷ|² is the trace of the offset block of JᵀJ: E[rᵢ²] = s² |Aŷᵢ|².
    let gain = at.jtj[(0, 0)] + at.jtj[(1, 1)] + at.jtj[(2, 2)];
    if !(gain > 0.0) {
        return None;
    }
    let dof = n / (n - N as f64);
    let s2 = at.cost / gain * dof;
    let noise = super::debias::axis_variances(points, &e, first, s2, dof);
    // The magnitude's bias is the optimum's; each step takes the scores at its own θ
    // (the first at the optimum, whose pass is `at`), the steps after it in the pass of
    // their normal equations.
    let scores = |e: &Ellipsoid| super::debias::ExpectedScores::new(e, &noise, P::matrix_part);
    let (c, beta) = fold_extra(points, &e, &scores(&e));
    // The corrected equation's value `g(θ) = Σ cᵢ(θ) − Jᵀr(θ)` at the optimum, and the first step.
    let g0 = c - at.jtr;
    let p0 = P::pack(&e);
    let mut p = p0 + at.jtj.cholesky()?.solve(&g0);
    let mut ellipsoid = P::unpack(&p);
    ellipsoid.shape.cholesky()?;
    let mut last = (p - p0).amax();
    if last < DEBIAS_STOP {
        return Some(Debiased { ellipsoid, noise_variance: noise, magnitude_bias: beta / n });
    }
    let pass = |frame: &Frame<'_>, e: &Ellipsoid| {
        let (at, (c, _)) = accumulate_with::<P, N, Unweighted, _>(frame, e, Unweighted, &scores(e));
        (c - at.jtr, at.jtj)
    };
    // The second step of a large recording, estimated: `g` and `JᵀJ` at the first step's
    // θ are the optimum's, exact, plus what the step changed beyond their linear part,
    // read off an even selection of the samples (a control variate). That change is
    // second order in the correction, and so is the second step; the selection reads it
    // within about 1/√m of itself for m samples of Gaussian noise, worse with outliers.
    // A second step below [`DEBIAS_SMALL_STEP`] is taken and ends the correction (the
    // steps after it shrink by about the noise level); a larger one is made again on
    // every sample, and so are the steps after it.
    let every = points.len().div_ceil(DEBIAS_SUBSET);
    if every > 1 {
        let selection: alloc::vec::Vec<Vector3<f64>> = points.points().step_by(every).collect();
        let selected = Frame::new(&selection, Vector3::zeros(), 1.0);
        let ((g_s0, h_s0), (g_s, h_s)) = (pass(&selected, &e), pass(&selected, &ellipsoid));
        let delta = p - p0;
        let w = n / selected.len() as f64;
        let g = g0 - at.jtj * delta + (g_s - g_s0 + h_s0 * delta) * w;
        let step = (at.jtj + (h_s - h_s0) * w).cholesky()?.solve(&g);
        if step.amax() < DEBIAS_SMALL_STEP {
            let estimated = P::unpack(&(p + step));
            if estimated.shape.cholesky().is_some() {
                return Some(Debiased {
                    ellipsoid: estimated,
                    noise_variance: noise,
                    magnitude_bias: beta / n,
                });
            }
        }
    }
    for _ in 0..DEBIAS_ROUNDS {
        let (g, h) = pass(points, &ellipsoid);
        let step = h.cholesky()?.solve(&g);
        p += step;
        ellipsoid = P::unpack(&p);
        ellipsoid.shape.cholesky()?;
        let size = step.amax();
        if size < DEBIAS_STOP || size * (size / last) < DEBIAS_STOP {
            break;
        }
        last = size;
    }
    Some(Debiased { ellipsoid, noise_variance: noise, magnitude_bias: beta / n })
}
