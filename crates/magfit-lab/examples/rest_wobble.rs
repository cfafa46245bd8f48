//! How far real rests wander, against the bound `magfit::rests::MAX_WOBBLE`: for each CSV
//! given as `FILE:T,X,Y,Z` (0-based columns of the time in seconds and the field), the
//! rests found by the noise test alone and with the bound, and each rest's wobble (the
//! largest RMS spread of a still window's readings about their mean, over the radius of
//! the sphere fitted to every reading); then the same readings shuffled, times kept.
//!
//! `cargo run --release -p magfit-lab --example rest_wobble -- broad.csv:0,1,2,3 …`
use magfit::nalgebra::Vector3;
use magfit::rests::{find_within, radius, Rest, BLOCK_SECONDS, MAX_WOBBLE};

fn read(spec: &str) -> (Vec<f64>, Vec<Vector3<f64>>) {
    let (file, cols) = spec.rsplit_once(':').expect("FILE:T,X,Y,Z");
    let c: Vec<usize> = cols.split(',').map(|k| k.parse().expect("a column")).collect();
    let text = std::fs::read_to_string(file).expect("a readable file");
    let (mut t, mut h) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let cells: Vec<&str> = line.split(',').collect();
        let v: Option<Vec<f64>> = c.iter().map(|&k| cells.get(k)?.trim().parse().ok()).collect();
        if let Some(v) = v.filter(|v| v.iter().all(|x| x.is_finite())) {
            t.push(v[0]);
            h.push(Vector3::new(v[1], v[2], v[3]));
        }
    }
    (t, h)
}

/// The largest RMS spread of a window of `BLOCK_SECONDS` inside `rest`, over `r`.
fn wobble(t: &[f64], h: &[Vector3<f64>], rest: &Rest, r: f64) -> f64 {
    let mut worst: f64 = 0.0;
    let mut end = rest.start;
    for start in rest.start..rest.end {
        while end < rest.end && t[end] - t[start] < BLOCK_SECONDS {
            end += 1;
        }
        let w = &h[start..end];
        let mean = w.iter().fold(Vector3::zeros(), |a, x| a + x) / w.len() as f64;
        let var = w.iter().map(|x| (x - mean).norm_squared()).sum::<f64>() / w.len() as f64;
        worst = worst.max(var.sqrt() / r);
    }
    worst
}

fn report(name: &str, t: &[f64], h: &[Vector3<f64>]) {
    let r = radius(h).unwrap_or(f64::NAN);
    let loose = find_within(t, h, f64::INFINITY);
    let bound = find_within(t, h, MAX_WOBBLE);
    let rows = |rs: &[Rest]| rs.iter().map(|x| x.end - x.start).sum::<usize>();
    let w: Vec<String> = loose.iter().map(|x| format!("{:.4}", wobble(t, h, x, r))).collect();
    println!(
        "{name}: {} readings; noise test alone: {} rests, {} rows, wobble [{}]; with the bound {MAX_WOBBLE}: {} rests, {} rows",
        h.len(),
        loose.len(),
        rows(&loose),
        w.join(", "),
        bound.len(),
        rows(&bound)
    );
}

fn main() {
    for spec in std::env::args().skip(1) {
        let (t, mut h) = read(&spec);
        let name = spec.rsplit_once(':').unwrap().0.rsplit('/').next().unwrap().to_string();
        report(&name, &t, &h);
        // Fisher–Yates with a fixed generator: the same shuffle each run.
        let mut rng = magfit_lab::sim::Random::new(1);
        for i in (1..h.len()).rev() {
            let j = (rng.uniform() * (i + 1) as f64) as usize;
            h.swap(i, j.min(i));
        }
        report(&format!("{name}, shuffled"), &t, &h);
    }
}
