//! The paper's fuzzy system (Gao et al. 2015, section 3): inputs X, Y, Z (normalised),
//! each Small, Middle or Large; 27 rules; zero-order TSK output.
//!
//! The paper gives nine rules and no membership parameters. The other eighteen follow its
//! monotone logic: a rule's output level is set by `t = y + z − x/2` over the input
//! levels (S = 0, M = 1, L = 2): Small error when `t ≥ 3`, Middle when `1 ≤ t < 3`,
//! Large when `t < 1`. The error so grows with X and falls with Y and Z, and X weighs
//! half as much as Y or Z, which is what rules 1, 7 and 9 of the paper show (X from S to
//! L leaves the output unchanged). All nine paper rules come out verbatim:
//!
//! | X \ (Y, Z) | S S | S M | S L | M S | M M | M L | L S | L M | L L |
//! |---|---|---|---|---|---|---|---|---|---|
//! | S | **L** | M | M | M | **M** | S | M | S | **S** |
//! | M | **L** | L | **M** | L | M | M | M | M | **S** |
//! | L | **L** | L | M | L | **M** | M | M | M | **S** |
//!
//! (bold: the paper's rules 1–9.) The output constants are log₁₀ of the predicted
//! full-sphere vector error ε, so `fuzzy_error = 10^TSK`; averaging in the log domain
//! suits an error that spans three decades.
//!
//! Membership functions: for each input, S is a left shoulder falling from `lo` to `mid`,
//! M a triangle `lo–mid–hi`, L a right shoulder rising from `mid` to `hi`. The constants
//! below were tuned on simulated windows by
//! `cargo run --release -- tune-fuzzy --windows 3000 --seed 1`, which prints this table.

use super::fuzzy::{And, FuzzySystem, Membership, Rule};
use alloc::vec;
use alloc::vec::Vec;

/// The paper's nine rules: (X, Y, Z) levels → output level, 0 = S, 1 = M, 2 = L.
pub const PAPER_RULES: [([usize; 3], usize); 9] = [
    ([0, 0, 0], 2),
    ([0, 1, 1], 1),
    ([0, 2, 2], 0),
    ([1, 0, 0], 2),
    ([1, 0, 2], 1),
    ([1, 2, 2], 0),
    ([2, 0, 0], 2),
    ([2, 1, 1], 1),
    ([2, 2, 2], 0),
];

/// Membership breakpoints `(lo, mid, hi)` of X/648, Y/(6R), Z/(4/3πR³).
/// Tuned by `magfit tune-fuzzy --windows 3000 --seed 1` (RMS log₁₀ error 0.580).
pub const BREAKPOINTS: [[f64; 3]; 3] =
    [[0.7809, 0.8349, 0.8426], [0.5075, 0.7181, 0.9200], [0.0443, 0.2476, 0.9735]];

/// log₁₀ ε of the outputs S, M, L (increasing, checked at compile time). Tuned by `magfit tune-fuzzy --windows 3000 --seed 1`.
pub const OUTPUTS: [f64; 3] = [-2.6897, -1.8009, -0.6021];

const _: () = assert!(OUTPUTS[0] < OUTPUTS[1] && OUTPUTS[1] < OUTPUTS[2]);

/// Names of the levels, for people.
pub const LEVELS: [&str; 3] = ["S", "M", "L"];

/// The output level of the rule with input levels `(x, y, z)`.
pub fn rule_output(levels: [usize; 3]) -> usize {
    let t = levels[1] as f64 + levels[2] as f64 - 0.5 * levels[0] as f64;
    if t >= 3.0 {
        0
    } else if t >= 1.0 {
        1
    } else {
        2
    }
}

/// The 27 rules in the order (X, Y, Z) = SSS, SSM, …, LLL.
pub fn rules() -> Vec<Rule> {
    (0..27)
        .map(|k| {
            let levels = [k / 9, (k / 3) % 3, k % 3];
            Rule { antecedent: levels.iter().map(|&l| Some(l)).collect(), consequent: rule_output(levels) }
        })
        .collect()
}

/// S, M, L membership functions from breakpoints `(lo, mid, hi)`.
pub fn sets([lo, mid, hi]: [f64; 3]) -> Vec<Membership> {
    let inf = f64::INFINITY;
    vec![
        Membership::Trapezoidal { a: -inf, b: -inf, c: lo, d: mid },
        Membership::Triangular { a: lo, b: mid, c: hi },
        Membership::Trapezoidal { a: mid, b: hi, c: inf, d: inf },
    ]
}

/// The paper's system with the given breakpoints.
pub fn system_with(breakpoints: &[[f64; 3]; 3]) -> FuzzySystem {
    FuzzySystem { inputs: breakpoints.iter().map(|&b| sets(b)).collect(), rules: rules(), and: And::Product }
}

/// The paper's system with magfit's tuned constants.
pub fn paper_system() -> FuzzySystem {
    system_with(&BREAKPOINTS)
}

/// The fuzzy prediction of ε from normalised indices, and each rule's firing strength.
///
/// ```
/// use magfit::judge::rules::{fuzzy_error, paper_system, OUTPUTS};
///
/// let system = paper_system();
/// // Few empty bins, full spans, full volume: a small predicted error.
/// let (good, firing) = fuzzy_error(&system, &OUTPUTS, [0.3, 1.0, 1.0]);
/// // Most bins empty, a narrow patch: a large one.
/// let (bad, _) = fuzzy_error(&system, &OUTPUTS, [0.95, 0.2, 0.01]);
/// assert!(good < 0.01 && bad > 0.1);
/// assert_eq!(firing.len(), 27);
/// ```
pub fn fuzzy_error(system: &FuzzySystem, outputs: &[f64; 3], x: [f64; 3]) -> (f64, Vec<f64>) {
    let firing = system.firing(&x);
    // The shoulders cover the whole line, so some rule always fires.
    let log_error = system.tsk(&x, outputs).unwrap_or(outputs[2]);
    (libm::pow(10.0, log_error), firing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nine_paper_rules_are_present_verbatim() {
        let rules = rules();
        assert_eq!(rules.len(), 27);
        for (levels, output) in PAPER_RULES {
            let k = levels[0] * 9 + levels[1] * 3 + levels[2];
            assert_eq!(rules[k].antecedent, levels.map(Some).to_vec());
            assert_eq!(rules[k].consequent, output, "rule {levels:?}");
        }
    }

    #[test]
    fn all_27_rules_are_monotone() {
        // Error level (0 = S … 2 = L) never falls as X grows, never rises as Y or Z grows.
        for k in 0..27 {
            let l = [k / 9, (k / 3) % 3, k % 3];
            for axis in 0..3 {
                if l[axis] < 2 {
                    let mut up = l;
                    up[axis] += 1;
                    let (a, b) = (rule_output(l), rule_output(up));
                    if axis == 0 {
                        assert!(b >= a, "{l:?} → {up:?}");
                    } else {
                        assert!(b <= a, "{l:?} → {up:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_full_sphere_predicts_small_error_and_a_patch_large() {
        let s = paper_system();
        let (full, _) = fuzzy_error(&s, &OUTPUTS, [0.7, 1.0, 0.95]);
        let (patch, _) = fuzzy_error(&s, &OUTPUTS, [0.98, 0.2, 0.01]);
        assert!(full < 0.005 && patch > 0.1, "{full} {patch}");
    }
}
