//! A DataFlash log of about `MB` megabytes for the page's benchmark (`web/tests/bench.mjs`):
//! two compasses turned through a hand-held walk, written as ArduPilot writes `MAG`.
//!
//! `cargo run --release -p magfit-wasm --example dataflash_log -- OUT.bin [MB]`

use magfit_lab::logs::{dataflash, Vehicle};
use magfit_lab::sim::{Coverage, Simulation};

fn main() {
    let mut args = std::env::args().skip(1);
    let out = args.next().expect("an output file");
    let megabytes: f64 = args.next().map_or(200.0, |m| m.parse().expect("megabytes"));
    // A MAG message is 35 bytes, one per compass per sample.
    let samples = (megabytes * 1e6 / 35.0 / 2.0) as usize;
    let vehicle = Vehicle::EXAMPLE;
    // The simulator's field is 50: milligauss of a 500 mG field.
    let readings = |seed| {
        Simulation::new(Coverage::Walk, samples, seed).run().samples.iter().map(|h| h * 10.0).collect()
    };
    let log = dataflash(&[(&vehicle, readings(1)), (&vehicle, readings(2))], false).binary();
    std::fs::write(&out, &log).expect("written");
    println!("{out}: {} samples per compass, {:.1} MB", samples, log.len() as f64 / 1e6);
}
