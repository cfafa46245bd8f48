//! A 3-D convex hull by quickhull (Barber, Dobkin & Huhdanpaa 1996), for volumes only.
//!
//! Written here because the hull is the largest part of judging a window: parry's
//! general-purpose hull took 43–109 µs of a 170–210 µs judgement of 200 samples. This
//! one keeps, for every face, the points outside it (its conflict list) and its three
//! neighbours, so each new point touches only the faces it sees. Points within `EPS` of
//! a face's plane count as inside, which makes quantised readings (many coplanar
//! samples) safe; the volume is then short by at most `EPS` times the surface area.
//!
//! Input is expected centred and scaled to unit spread (see `hull::hull_volume`).

use alloc::vec;
use alloc::vec::Vec;
use nalgebra::Vector3;

/// Distance from a face's plane, in units of the spread, below which a point is inside.
const EPS: f64 = 1e-10;

struct Face {
    v: [usize; 3],
    normal: Vector3<f64>,
    offset: f64,
    /// Neighbour across edge `v[k] → v[k + 1]`.
    next: [usize; 3],
    outside: Vec<usize>,
    alive: bool,
}

fn plane(p: &[Vector3<f64>], v: [usize; 3]) -> (Vector3<f64>, f64) {
    let n = (p[v[1]] - p[v[0]]).cross(&(p[v[2]] - p[v[0]]));
    let n = n / n.norm().max(f64::MIN_POSITIVE);
    (n, n.dot(&p[v[0]]))
}

/// Volume of the convex hull of `p`, or `None` when the points span no volume.
pub(crate) fn volume(p: &[Vector3<f64>]) -> Option<f64> {
    let start = initial_tetrahedron(p)?;
    let centroid = start.iter().fold(Vector3::zeros(), |a, &i| a + p[i]) / 4.0;
    // Four faces, each oriented so that the centroid is inside (negative side).
    let mut faces: Vec<Face> = Vec::with_capacity(4 * p.len().min(4096));
    let tri = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
    for t in tri {
        let mut v = t.map(|k| start[k]);
        let (mut n, mut d) = plane(p, v);
        if n.dot(&centroid) - d > 0.0 {
            v.swap(1, 2);
            (n, d) = plane(p, v);
        }
        faces.push(Face { v, normal: n, offset: d, next: [0; 3], outside: Vec::new(), alive: true });
    }
    link_all(&mut faces);
    // Conflict lists: each remaining point goes to the first face it is outside of.
    for (i, q) in p.iter().enumerate() {
        if start.contains(&i) {
            continue;
        }
        if let Some(f) = (0..4).find(|&f| faces[f].normal.dot(q) - faces[f].offset > EPS) {
            faces[f].outside.push(i);
        }
    }
    let mut visible: Vec<usize> = Vec::new();
    let mut horizon: Vec<(usize, usize, usize)> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    let mut mark = vec![0usize; faces.len()];
    let mut round = 0usize;
    // Emptied conflict lists, kept for reuse: allocation would otherwise dominate.
    let mut pool: Vec<Vec<usize>> = Vec::new();
    // Faces that may have points outside them; dead or emptied ones are skipped.
    let mut pending: Vec<usize> = (0..4).filter(|&f| !faces[f].outside.is_empty()).collect();
    while let Some(f0) = pending.pop() {
        if !faces[f0].alive || faces[f0].outside.is_empty() {
            continue;
        }
        // The farthest point outside this face.
        let apex = *faces[f0]
            .outside
            .iter()
            .max_by(|&&a, &&b| {
                let fa = &faces[f0];
                (fa.normal.dot(&p[a]) - fa.offset).total_cmp(&(fa.normal.dot(&p[b]) - fa.offset))
            })
            .expect("non-empty");
        round += 1;
        mark.resize(faces.len(), 0);
        // Faces the apex sees, by search over neighbours from f0.
        visible.clear();
        stack.clear();
        stack.push(f0);
        mark[f0] = round;
        while let Some(f) = stack.pop() {
            visible.push(f);
            for k in 0..3 {
                let g = faces[f].next[k];
                if mark[g] != round && faces[g].normal.dot(&p[apex]) - faces[g].offset > EPS {
                    mark[g] = round;
                    stack.push(g);
                }
            }
        }
        // Horizon: edges of visible faces whose neighbour is not visible, as (a, b, across).
        horizon.clear();
        for &f in &visible {
            for k in 0..3 {
                let g = faces[f].next[k];
                if mark[g] != round {
                    horizon.push((faces[f].v[k], faces[f].v[(k + 1) % 3], g));
                }
            }
        }
        // Order the horizon into a loop a → b → …
        for k in 0..horizon.len().saturating_sub(1) {
            let b = horizon[k].1;
            let j = (k + 1..horizon.len()).find(|&j| horizon[j].0 == b)?;
            horizon.swap(k + 1, j);
        }
        // A cone of new faces from the horizon to the apex.
        let first = faces.len();
        let m = horizon.len();
        for (k, &(a, b, across)) in horizon.iter().enumerate() {
            let v = [a, b, apex];
            let (normal, offset) = plane(p, v);
            let id = first + k;
            let prev = first + (k + m - 1) % m;
            let next = first + (k + 1) % m;
            let outside = pool.pop().unwrap_or_default();
            faces.push(Face { v, normal, offset, next: [across, next, prev], outside, alive: true });
            // The old neighbour now borders the new face across (b, a).
            let g = &mut faces[across];
            if let Some(e) = (0..3).find(|&e| g.v[e] == b && g.v[(e + 1) % 3] == a) {
                g.next[e] = id;
            }
        }
        // Hand the visible faces' points to the new faces; points inside all are dropped.
        for &f in &visible {
            faces[f].alive = false;
            let mut points = core::mem::take(&mut faces[f].outside);
            for &i in &points {
                if i == apex {
                    continue;
                }
                if let Some(g) =
                    (first..first + m).find(|&g| faces[g].normal.dot(&p[i]) - faces[g].offset > EPS)
                {
                    faces[g].outside.push(i);
                }
            }
            points.clear();
            pool.push(points);
        }
        pending.extend((first..first + m).filter(|&g| !faces[g].outside.is_empty()));
    }
    let six: f64 =
        faces.iter().filter(|f| f.alive).map(|f| p[f.v[0]].dot(&p[f.v[1]].cross(&p[f.v[2]]))).sum();
    Some(six.abs() / 6.0)
}

/// Four points spanning a volume: the extremes along x, then the farthest from their
/// line, then the farthest from that plane.
fn initial_tetrahedron(p: &[Vector3<f64>]) -> Option<[usize; 4]> {
    let (mut lo, mut hi) = (0, 0);
    for i in 0..p.len() {
        if p[i].x < p[lo].x {
            lo = i;
        }
        if p[i].x > p[hi].x {
            hi = i;
        }
    }
    let axis = p[hi] - p[lo];
    if axis.norm() < EPS {
        return None;
    }
    let u = axis.normalize();
    let far_line = (0..p.len()).max_by(|&a, &b| {
        let da = (p[a] - p[lo]).cross(&u).norm_squared();
        let db = (p[b] - p[lo]).cross(&u).norm_squared();
        da.total_cmp(&db)
    })?;
    let n = (p[far_line] - p[lo]).cross(&u);
    if n.norm() < EPS {
        return None;
    }
    let n = n.normalize();
    let far_plane = (0..p.len())
        .max_by(|&a, &b| (p[a] - p[lo]).dot(&n).abs().total_cmp(&(p[b] - p[lo]).dot(&n).abs()))?;
    if (p[far_plane] - p[lo]).dot(&n).abs() < EPS {
        return None;
    }
    Some([lo, hi, far_line, far_plane])
}

/// Neighbour links for the first four faces, from their shared edges.
fn link_all(faces: &mut [Face]) {
    for f in 0..faces.len() {
        for k in 0..3 {
            let (a, b) = (faces[f].v[k], faces[f].v[(k + 1) % 3]);
            let g = (0..faces.len())
                .find(|&g| g != f && (0..3).any(|e| faces[g].v[e] == b && faces[g].v[(e + 1) % 3] == a))
                .unwrap_or(f);
            faces[f].next[k] = g;
        }
    }
}
