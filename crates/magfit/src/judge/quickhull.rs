//! A 3-D convex hull by quickhull (Barber, Dobkin & Huhdanpaa 1996), for volumes only.
//!
//! Written here because the hull is the largest part of judging a window: parry's
//! general-purpose hull took 43–109 µs of a 170–210 µs judgement of 200 samples. Every
//! face keeps the points outside it (its conflict list, a linked list through one array,
//! with the farthest point noted as points arrive) and its three neighbours, so each new
//! apex touches only the faces it sees. Faces are only appended and visited once, in
//! the order they were made, so no queue is kept. Points within `EPS` of a face's plane count as inside, which makes
//! quantised readings (many coplanar samples) safe; the volume is then short by at most
//! `EPS` times the surface area.
//!
//! Input is expected centred and scaled to unit spread (see `hull::hull_volume`).

use alloc::vec;
use alloc::vec::Vec;
use nalgebra::Vector3;

/// Distance from a face's plane, in units of the spread, below which a point is inside.
const EPS: f64 = 1e-10;
/// No point / no face.
const NONE: u32 = u32::MAX;

#[derive(Clone, Copy)]
struct Face {
    /// Outward normal, not normalised: a square root and a division per face were the
    /// largest single cost of the hull (their latency).
    normal: Vector3<f64>,
    /// `normal · x` on the plane.
    offset: f64,
    /// `(EPS · |normal|)²`: distances compare squared, without the square root.
    tolerance: f64,
    v: [u32; 3],
    /// Neighbour across edge `v[k] → v[k + 1]`.
    next: [u32; 3],
    /// First point of the conflict list.
    head: u32,
    /// The conflict list's farthest point, and its distance.
    far: u32,
    far_distance: f64,
    alive: bool,
}

impl Face {
    // Inlined by force: left to itself the compiler calls these out of line from the main
    // loop, which measured 1.5–2× slower.
    #[inline(always)]
    fn new(p: &[Vector3<f64>], v: [u32; 3], next: [u32; 3]) -> Face {
        let (a, b, c) = (p[v[0] as usize], p[v[1] as usize], p[v[2] as usize]);
        let normal = (b - a).cross(&(c - a));
        Face {
            normal,
            offset: normal.dot(&a),
            tolerance: EPS * EPS * normal.norm_squared(),
            v,
            next,
            head: NONE,
            far: NONE,
            far_distance: f64::NEG_INFINITY,
            alive: true,
        }
    }

    #[inline(always)]
    fn distance(&self, q: &Vector3<f64>) -> f64 {
        self.normal.dot(q) - self.offset
    }

    /// Whether a point `distance` above the plane (in units of `|normal|`) is outside by
    /// more than `EPS`.
    #[inline(always)]
    fn outside(&self, distance: f64) -> bool {
        distance > 0.0 && distance * distance > self.tolerance
    }
}

/// The faces of one hull and the links of their conflict lists.
struct Hull {
    faces: Vec<Face>,
    /// Next point in the same conflict list.
    link: Vec<u32>,
}

impl Hull {
    #[inline(always)]
    fn add_conflict(&mut self, f: u32, i: u32, distance: f64) {
        let face = &mut self.faces[f as usize];
        self.link[i as usize] = face.head;
        face.head = i;
        if distance > face.far_distance {
            face.far_distance = distance;
            face.far = i;
        }
    }

    /// Give point `i` to the first of `faces` it is outside of, if any.
    #[inline(always)]
    fn assign(&mut self, p: &[Vector3<f64>], faces: core::ops::Range<u32>, i: u32) {
        let q = &p[i as usize];
        for f in faces {
            let d = self.faces[f as usize].distance(q);
            if self.faces[f as usize].outside(d) {
                self.add_conflict(f, i, d);
                return;
            }
        }
    }
}

/// Volume of the convex hull of `p`, or `None` when the points span no volume.
pub(crate) fn volume(p: &[Vector3<f64>]) -> Option<f64> {
    let n = u32::try_from(p.len()).ok()?;
    let start = initial_tetrahedron(p)?.map(|i| i as u32);
    let centroid = start.iter().fold(Vector3::zeros(), |a, &i| a + p[i as usize]) / 4.0;
    let mut hull = Hull { faces: Vec::with_capacity(6 * p.len() + 8), link: vec![NONE; p.len()] };
    // Four faces, each oriented so that the centroid is inside (negative side).
    for t in [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]] {
        let mut v = t.map(|k| start[k]);
        if Face::new(p, v, [NONE; 3]).distance(&centroid) > 0.0 {
            v.swap(1, 2);
        }
        hull.faces.push(Face::new(p, v, [NONE; 3]));
    }
    link_all(&mut hull.faces);
    // Conflict lists: each remaining point goes to the first face it is outside of. (The
    // four corners are skipped by comparison, not `start.contains`: the compiler turned
    // that into a vector search per point with a stalling reduction, 15 % of the hull.)
    let [s0, s1, s2, s3] = start;
    for i in 0..n {
        if i != s0 && i != s1 && i != s2 && i != s3 {
            hull.assign(p, 0..4, i);
        }
    }

    let mut visible: Vec<u32> = Vec::with_capacity(64);
    let mut stack: Vec<u32> = Vec::with_capacity(64);
    let mut horizon: Vec<(u32, u32, u32)> = Vec::with_capacity(64);
    let mut mark: Vec<u32> = vec![0; hull.faces.capacity()];
    // Where each vertex's horizon edge is, valid when its stamp is this round's.
    let mut edge_from = vec![0u32; p.len()];
    let mut edge_stamp = vec![0u32; p.len()];
    let mut round = 0u32;
    // Faces are only ever appended, and only new faces receive points: one pass over the
    // faces in the order they were made visits every face that has points outside it.
    let mut cursor = 0;
    while cursor < hull.faces.len() {
        let f0 = cursor as u32;
        cursor += 1;
        let (alive, head, apex) = {
            let face = &hull.faces[f0 as usize];
            (face.alive, face.head, face.far)
        };
        if !alive || head == NONE {
            continue;
        }
        let top = p[apex as usize];
        round += 1;
        if mark.len() < hull.faces.len() + 64 {
            mark.resize(2 * mark.len() + 64, 0);
        }
        // Faces the apex sees, by search over neighbours from f0.
        visible.clear();
        stack.clear();
        stack.push(f0);
        mark[f0 as usize] = round;
        while let Some(f) = stack.pop() {
            visible.push(f);
            for g in hull.faces[f as usize].next {
                let face = &hull.faces[g as usize];
                if mark[g as usize] != round && face.outside(face.distance(&top)) {
                    mark[g as usize] = round;
                    stack.push(g);
                }
            }
        }
        // Horizon: edges of visible faces whose neighbour is not visible, as (a, b, across).
        horizon.clear();
        for &f in &visible {
            let face = &mut hull.faces[f as usize];
            face.alive = false;
            for k in 0..3 {
                let g = face.next[k];
                if mark[g as usize] != round {
                    let a = face.v[k];
                    if edge_stamp[a as usize] == round {
                        return None; // two horizon edges leave one vertex: not a simple loop
                    }
                    edge_stamp[a as usize] = round;
                    edge_from[a as usize] = horizon.len() as u32;
                    horizon.push((a, face.v[(k + 1) % 3], g));
                }
            }
        }
        // A cone of new faces from the horizon, walked as a loop a → b → …, to the apex.
        let m = horizon.len() as u32;
        let first = hull.faces.len() as u32;
        let mut at = 0usize;
        for k in 0..m {
            let (a, b, across) = horizon[at];
            if k > 0 && at == 0 {
                return None; // the horizon closed early: more than one loop
            }
            // Neighbours in the cone, without `%`: an integer division per face showed in
            // the profile.
            let after = if k + 1 == m { first } else { first + k + 1 };
            let before = if k == 0 { first + m - 1 } else { first + k - 1 };
            let next = [across, after, before];
            hull.faces.push(Face::new(p, [a, b, apex], next));
            // The old neighbour now borders the new face across (b, a).
            let g = &mut hull.faces[across as usize];
            if let Some(e) = (0..3).find(|&e| g.v[e] == b && g.v[(e + 1) % 3] == a) {
                g.next[e] = first + k;
            }
            if edge_stamp[b as usize] != round {
                return None; // the horizon does not close
            }
            at = edge_from[b as usize] as usize;
        }
        if at != 0 {
            return None;
        }
        // Hand the visible faces' points to the new faces; points inside all of them are
        // inside the hull. A point's link is read before its new list overwrites it.
        for &f in &visible {
            let mut i = hull.faces[f as usize].head;
            while i != NONE {
                let next = hull.link[i as usize];
                if i != apex {
                    hull.assign(p, first..first + m, i);
                }
                i = next;
            }
        }
    }
    let six: f64 = hull
        .faces
        .iter()
        // The tetrahedron from the origin to face (a, b, c) has six times the volume
        // a · (b × c), which is a · ((b − a) × (c − a)): the face's offset.
        .map(|f| if f.alive { f.offset } else { 0.0 })
        .sum();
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
    // Each key once per point (a comparison closure would compute it twice).
    let farthest = |key: &dyn Fn(&Vector3<f64>) -> f64| {
        let mut best = (0, f64::NEG_INFINITY);
        for (i, q) in p.iter().enumerate() {
            let k = key(q);
            if k > best.1 {
                best = (i, k);
            }
        }
        best
    };
    let (far_line, _) = farthest(&|q| (q - p[lo]).cross(&u).norm_squared());
    let n = (p[far_line] - p[lo]).cross(&u);
    if n.norm() < EPS {
        return None;
    }
    let n = n.normalize();
    let (far_plane, d) = farthest(&|q| (q - p[lo]).dot(&n).abs());
    if d < EPS {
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
            faces[f].next[k] = g as u32;
        }
    }
}
