//! Centring, scaling and the one moment accumulation every closed-form fit shares.
//!
//! Inputs come in raw counts (offset 6000, radius 1000) and in gauss (radius 0.3). The
//! fits work on `x = (h − centre) / scale`, with `centre` the mean and `scale` the RMS
//! distance from it, so both are as accurate; results are mapped back at the end. The
//! algebraic fits are invariant under this map (translation and uniform scaling act
//! linearly on the quadric coefficients), so nothing is lost by it.

use crate::math::sqrt;
use crate::Error;
use alloc::vec::Vec;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Samples seen in a local frame, `x = (h − centre) / scale`, mapped as they are read
/// rather than copied: a million samples cost no second buffer. A frame may see only the
/// samples a mask keeps (the inliers of a robust fit), again without a copy.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame<'a> {
    samples: &'a [Vector3<f64>],
    keep: Option<&'a [bool]>,
    len: usize,
    pub centre: Vector3<f64>,
    pub scale: f64,
}

impl<'a> Frame<'a> {
    /// The frame about `centre` in units of `scale`.
    pub fn new(samples: &'a [Vector3<f64>], centre: Vector3<f64>, scale: f64) -> Self {
        Frame { samples, keep: None, len: samples.len(), centre, scale }
    }

    /// The samples `keep` marks (`len` of them), about `centre` in units of `scale`: a
    /// frame already found for them.
    pub fn kept(
        samples: &'a [Vector3<f64>],
        keep: Option<&'a [bool]>,
        len: usize,
        centre: Vector3<f64>,
        scale: f64,
    ) -> Self {
        Frame { samples, keep, len, centre, scale }
    }

    /// The frame of zero mean and unit RMS radius: the fits' working coordinates.
    #[cfg(test)]
    pub fn normalised(samples: &'a [Vector3<f64>]) -> Result<Self, Error> {
        Self::normalised_kept(samples, None)
    }

    /// The frame of zero mean and unit RMS radius of the samples `keep` marks (all of
    /// them without it): the fits' working coordinates.
    pub fn normalised_kept(samples: &'a [Vector3<f64>], keep: Option<&'a [bool]>) -> Result<Self, Error> {
        let finite = |h: &Vector3<f64>| h.iter().all(|v| v.is_finite());
        let bad = crate::par::fold_chunks(
            samples,
            |o, c| c.iter().position(|h| !finite(h)).map(|i| o + i),
            |a, b| a.or(b),
        );
        if let Some(index) = bad.flatten() {
            return Err(Error::NonFinite { index });
        }
        let len = keep.map_or(samples.len(), |k| k.iter().filter(|&&k| k).count());
        let raw = Frame { samples, keep, len, centre: Vector3::zeros(), scale: 1.0 };
        let n = len as f64;
        // Mean without overflow for values near f64::MAX: scale before summing.
        let inv_n = 1.0 / n;
        let centre = raw
            .fold_chunks(|f| f.points().fold(Vector3::zeros(), |acc, s| acc + s * inv_n), |a, b| a + b)
            .unwrap_or_default();
        let (max_dev, squares) = raw
            .fold_chunks(
                |f| {
                    f.points().fold((0.0f64, 0.0), |(m, q), s| {
                        let d = s - centre;
                        (m.max(d.amax()), q + d.norm_squared())
                    })
                },
                |a, b| (a.0.max(b.0), a.1 + b.1),
            )
            .unwrap_or((0.0, 0.0));
        let magnitude = centre.amax().max(max_dev);
        if !(max_dev > 1e-12 * magnitude) {
            return Err(Error::Identical);
        }
        // The plain sum of squares overflows or underflows only for extreme inputs; they
        // take a second pass in units of the largest deviation.
        let rms = if squares.is_finite() && squares > 1e-200 {
            sqrt(squares * inv_n)
        } else {
            sqrt(raw.points().map(|s| ((s - centre) / max_dev).norm_squared()).sum::<f64>() * inv_n) * max_dev
        };
        Ok(Frame { samples, keep, len, centre, scale: rms })
    }

    /// `map` of consecutive parts of the frame (see [`crate::par`]), the results combined
    /// in order; `map` is also told how many of the frame's points come before its part.
    #[cfg_attr(feature = "pass-timing", track_caller)]
    pub fn fold_chunks_at<T: Send>(
        &self,
        map: impl Fn(&Frame<'_>, usize) -> T + Sync + Send,
        combine: impl FnMut(T, T) -> T,
    ) -> Option<T> {
        let keep = self.keep;
        // Points before each chunk and after the last, for a masked frame (its points are
        // not its samples): each part's count is then a difference.
        let before: Vec<usize> = match keep {
            Some(k) if self.samples.len() > crate::par::CHUNK => {
                let mut at = 0;
                core::iter::once(0)
                    .chain(k.chunks(crate::par::CHUNK).map(|c| {
                        at += c.iter().filter(|&&b| b).count();
                        at
                    }))
                    .collect()
            }
            _ => Vec::new(),
        };
        let (centre, scale, len) = (self.centre, self.scale, self.len);
        crate::par::fold_chunks(
            self.samples,
            |o, c| {
                let k = keep.map(|k| &k[o..o + c.len()]);
                // One chunk is the whole frame; of several, the counts come from `before`.
                let (first, len) = match (keep, before.get(o / crate::par::CHUNK..=o / crate::par::CHUNK + 1))
                {
                    (None, _) => (o, c.len()),
                    (Some(_), Some(&[a, b])) => (a, b - a),
                    (Some(_), _) => (0, len),
                };
                map(&Frame { samples: c, keep: k, len, centre, scale }, first)
            },
            combine,
        )
    }

    /// [`Frame::fold_chunks_at`] for maps that need not know where their part starts.
    #[cfg_attr(feature = "pass-timing", track_caller)]
    pub fn fold_chunks<T: Send>(
        &self,
        map: impl Fn(&Frame<'_>) -> T + Sync + Send,
        combine: impl FnMut(T, T) -> T,
    ) -> Option<T> {
        self.fold_chunks_at(|f, _| map(f), combine)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.len
    }

    /// The samples in this frame.
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        let inv = 1.0 / self.scale;
        let keep = self.keep;
        self.samples
            .iter()
            .enumerate()
            .filter(move |(i, _)| keep.is_none_or(|k| k[*i]))
            .map(move |(_, h)| (h - self.centre) * inv)
    }

    /// Map a point of this frame back to raw coordinates.
    pub fn raw_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.centre + x * self.scale
    }
}

/// Covariance of points with zero mean, read off their scatter matrix: the monomials
/// `2x, 2y, 2z` make `S[6 + i][6 + j] = 4 Σ xᵢ xⱼ`.
pub(crate) fn covariance(s: &SMatrix<f64, 10, 10>) -> Matrix3<f64> {
    let n = s[(9, 9)];
    Matrix3::from_fn(|i, j| s[(6 + i, 6 + j)] / (4.0 * n))
}

/// An ellipsoid `{x : |shape · (x − centre)| = 1}` with `shape` symmetric positive
/// definite: the calibration before its scale is fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ellipsoid {
    pub centre: Vector3<f64>,
    pub shape: Matrix3<f64>,
}

/// The monomials of a general quadric, in the order the fits use:
/// `[x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]`, so that the quadric
/// `a x² + b y² + c z² + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0`
/// has coefficient vector `(a, b, c, f, g, h, p, q, r, d)`.
pub(crate) fn monomials(p: &Vector3<f64>) -> [f64; 10] {
    let (x, y, z) = (p.x, p.y, p.z);
    [x * x, y * y, z * z, 2.0 * y * z, 2.0 * x * z, 2.0 * x * y, 2.0 * x, 2.0 * y, 2.0 * z, 1.0]
}

/// [`scatter`] of a frame's points, its chunks on every core.
pub(crate) fn scatter_frame(frame: &Frame<'_>) -> SMatrix<f64, 10, 10> {
    frame.fold_chunks(|f| scatter(f.points()), |a, b| a + b).unwrap_or_else(SMatrix::zeros)
}

/// The scatter matrix `S = Σ d dᵀ` of the monomials `d` over all points: the sufficient
/// statistic of every algebraic fit (sphere, axis-aligned and Li–Griffiths alike).
///
/// Eight points' monomials are gathered column by column and `S` takes them as 55 short
/// dot products (as the refinement's pass does): a rank-one update per point keeps 55
/// accumulators live, more than the registers hold.
pub(crate) fn scatter(points: impl Iterator<Item = Vector3<f64>>) -> SMatrix<f64, 10, 10> {
    const BLOCK: usize = 8;
    let mut s = [[0.0f64; 10]; 10];
    let mut columns = [[0.0f64; BLOCK]; 10];
    let mut fill = 0;
    let flush = |columns: &[[f64; BLOCK]; 10], s: &mut [[f64; 10]; 10]| {
        for i in 0..10 {
            for j in i..10 {
                let mut acc = [0.0f64; 2];
                for k in (0..BLOCK).step_by(2) {
                    acc[0] += columns[i][k] * columns[j][k];
                    acc[1] += columns[i][k + 1] * columns[j][k + 1];
                }
                s[i][j] += acc[0] + acc[1];
            }
        }
    };
    for p in points {
        let d = monomials(&p);
        for i in 0..10 {
            columns[i][fill] = d[i];
        }
        fill += 1;
        if fill == BLOCK {
            flush(&columns, &mut s);
            fill = 0;
        }
    }
    if fill > 0 {
        for column in columns.iter_mut() {
            column[fill..].fill(0.0);
        }
        flush(&columns, &mut s);
    }
    SMatrix::from_fn(|i, j| if i <= j { s[i][j] } else { s[j][i] })
}

/// The ellipsoid of a quadric coefficient vector `(a, b, c, f, g, h, p, q, r, d)`, or
/// [`Error::NotEllipsoid`] when the quadric is not one.
pub(crate) fn quadric_to_ellipsoid(v: &[f64; 10]) -> Result<Ellipsoid, Error> {
    let q = Matrix3::new(v[0], v[5], v[4], v[5], v[1], v[3], v[4], v[3], v[2]);
    let u = Vector3::new(v[6], v[7], v[8]);
    let centre = -(q.try_inverse().ok_or(Error::NotEllipsoid)? * u);
    let k = centre.dot(&(q * centre)) - v[9];
    if !(k.abs() > 0.0) {
        return Err(Error::NotEllipsoid);
    }
    let shape = crate::math::sym_pow(&(q / k), 0.5).ok_or(Error::NotEllipsoid)?;
    if !centre.iter().chain(shape.iter()).all(|x| x.is_finite()) {
        return Err(Error::NotEllipsoid);
    }
    Ok(Ellipsoid { centre, shape })
}
