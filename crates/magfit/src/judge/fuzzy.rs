//! A small fuzzy inference engine: membership functions, rules, and two kinds of output.
//!
//! * Zero-order Takagi–Sugeno–Kang: each rule's consequent is a constant; the output is
//!   the firing-strength-weighted average of the constants (the "centre" defuzzification
//!   of Gao et al. 2015, section 3).
//! * Mamdani: each rule's consequent is a fuzzy set, clipped at the rule's strength; the
//!   clipped sets are joined by maximum and the output is their centroid.
//!
//! Written here because no maintained `no_std` crate offers both; it is a few dozen lines.

use alloc::vec::Vec;

/// A membership function: the degree (0–1) to which a value belongs to a fuzzy set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Membership {
    /// Rises from `a` to 1 at `b`, falls to 0 at `c`.
    Triangular {
        /// Left foot.
        a: f64,
        /// Peak.
        b: f64,
        /// Right foot.
        c: f64,
    },
    /// Rises from `a` to 1 at `b`, stays 1 to `c`, falls to 0 at `d`. Infinite `a = b`
    /// or `c = d` give open shoulders.
    Trapezoidal {
        /// Left foot.
        a: f64,
        /// Left shoulder.
        b: f64,
        /// Right shoulder.
        c: f64,
        /// Right foot.
        d: f64,
    },
    /// `exp(−(x − mean)² / (2σ²))`.
    Gaussian {
        /// Centre.
        mean: f64,
        /// Width.
        sigma: f64,
    },
}

impl Membership {
    /// The degree of membership of `x`.
    ///
    /// ```
    /// use magfit::judge::fuzzy::Membership;
    /// let m = Membership::Triangular { a: 0.0, b: 1.0, c: 3.0 };
    /// assert_eq!(m.degree(0.5), 0.5);
    /// assert_eq!(m.degree(2.0), 0.5);
    /// assert_eq!(m.degree(4.0), 0.0);
    /// ```
    pub fn degree(&self, x: f64) -> f64 {
        match *self {
            Membership::Triangular { a, b, c } => Membership::Trapezoidal { a, b, c: b, d: c }.degree(x),
            Membership::Trapezoidal { a, b, c, d } => {
                if x < a || x > d {
                    0.0
                } else if x < b {
                    (x - a) / (b - a)
                } else if x <= c {
                    1.0
                } else {
                    (d - x) / (d - c)
                }
            }
            Membership::Gaussian { mean, sigma } => {
                let z = (x - mean) / sigma;
                libm::exp(-0.5 * z * z)
            }
        }
    }
}

/// How the antecedents of a rule combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum And {
    /// Product of the degrees.
    Product,
    /// Minimum of the degrees.
    Minimum,
}

/// `IF input₀ is set[0] AND input₁ is set[1] … THEN consequent`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rule {
    /// For each input, the index of its fuzzy set, or `None` for "any".
    pub antecedent: Vec<Option<usize>>,
    /// Index of the output constant (TSK) or output set (Mamdani).
    pub consequent: usize,
}

/// Inputs' fuzzy sets and the rules over them.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzySystem {
    /// For each input, its fuzzy sets.
    pub inputs: Vec<Vec<Membership>>,
    /// The rule base.
    pub rules: Vec<Rule>,
    /// The AND operator.
    pub and: And,
}

impl FuzzySystem {
    /// The firing strength of each rule for the input vector `x`.
    pub fn firing(&self, x: &[f64]) -> Vec<f64> {
        self.rules
            .iter()
            .map(|rule| {
                let degrees = rule
                    .antecedent
                    .iter()
                    .zip(x)
                    .zip(&self.inputs)
                    .filter_map(|((set, &xi), sets)| set.map(|s| sets[s].degree(xi)));
                match self.and {
                    And::Product => degrees.product(),
                    And::Minimum => degrees.fold(1.0, f64::min),
                }
            })
            .collect()
    }

    /// Zero-order TSK output: `Σ wᵣ·outputs[consequentᵣ] / Σ wᵣ`; `None` when no rule fires.
    ///
    /// ```
    /// use magfit::judge::fuzzy::{And, FuzzySystem, Membership, Rule};
    /// let low = Membership::Trapezoidal { a: f64::NEG_INFINITY, b: f64::NEG_INFINITY, c: 0.0, d: 1.0 };
    /// let high = Membership::Trapezoidal { a: 0.0, b: 1.0, c: f64::INFINITY, d: f64::INFINITY };
    /// let system = FuzzySystem {
    ///     inputs: vec![vec![low, high]],
    ///     rules: vec![
    ///         Rule { antecedent: vec![Some(0)], consequent: 0 },
    ///         Rule { antecedent: vec![Some(1)], consequent: 1 },
    ///     ],
    ///     and: And::Product,
    /// };
    /// // At 0.25 the rules fire 0.75 and 0.25: 0.75·10 + 0.25·20 = 12.5.
    /// assert_eq!(system.tsk(&[0.25], &[10.0, 20.0]), Some(12.5));
    /// ```
    pub fn tsk(&self, x: &[f64], outputs: &[f64]) -> Option<f64> {
        let w = self.firing(x);
        let total: f64 = w.iter().sum();
        if !(total > 0.0) {
            return None;
        }
        Some(w.iter().zip(&self.rules).map(|(w, r)| w * outputs[r.consequent]).sum::<f64>() / total)
    }

    /// Mamdani output: the centroid over `[lo, hi]` (sampled at `steps` points) of the
    /// maximum of the output sets clipped at their rules' strengths; `None` when no rule fires.
    pub fn mamdani(&self, x: &[f64], outputs: &[Membership], lo: f64, hi: f64, steps: usize) -> Option<f64> {
        let w = self.firing(x);
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..steps {
            let y = lo + (hi - lo) * (k as f64 + 0.5) / steps as f64;
            let mu = w
                .iter()
                .zip(&self.rules)
                .map(|(w, r)| w.min(outputs[r.consequent].degree(y)))
                .fold(0.0, f64::max);
            num += mu * y;
            den += mu;
        }
        (den > 0.0).then(|| num / den)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    const INF: f64 = f64::INFINITY;

    #[test]
    fn membership_shapes_by_hand() {
        let tri = Membership::Triangular { a: 1.0, b: 2.0, c: 4.0 };
        assert_eq!(
            [tri.degree(1.0), tri.degree(1.5), tri.degree(2.0), tri.degree(3.0), tri.degree(5.0)],
            [0.0, 0.5, 1.0, 0.5, 0.0]
        );
        let trap = Membership::Trapezoidal { a: 0.0, b: 1.0, c: 2.0, d: 4.0 };
        assert_eq!(
            [trap.degree(0.25), trap.degree(1.5), trap.degree(3.0), trap.degree(-1.0)],
            [0.25, 1.0, 0.5, 0.0]
        );
        let left = Membership::Trapezoidal { a: -INF, b: -INF, c: 0.25, d: 0.75 };
        assert_eq!([left.degree(-100.0), left.degree(0.5), left.degree(0.75)], [1.0, 0.5, 0.0]);
        let g = Membership::Gaussian { mean: 1.0, sigma: 2.0 };
        assert_eq!(g.degree(1.0), 1.0);
        assert!((g.degree(3.0) - libm::exp(-0.5)).abs() < 1e-15);
    }

    /// Two inputs, two sets each, four rules; worked by hand.
    fn two_by_two(and: And) -> FuzzySystem {
        let low = Membership::Triangular { a: -1.0, b: 0.0, c: 1.0 };
        let high = Membership::Triangular { a: 0.0, b: 1.0, c: 2.0 };
        let rule = |a, b, c| Rule { antecedent: vec![Some(a), Some(b)], consequent: c };
        FuzzySystem {
            inputs: vec![vec![low, high], vec![low, high]],
            rules: vec![rule(0, 0, 0), rule(0, 1, 1), rule(1, 0, 1), rule(1, 1, 2)],
            and,
        }
    }

    #[test]
    fn tsk_by_hand() {
        // x = (0.2, 0.6): low(0.2) = 0.8, high(0.2) = 0.2, low(0.6) = 0.4, high(0.6) = 0.6.
        let s = two_by_two(And::Product);
        let w = s.firing(&[0.2, 0.6]);
        let expect = [0.32, 0.48, 0.08, 0.12];
        for (a, b) in w.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12);
        }
        // Σw = 1: 0.32·0 + 0.56·5 + 0.12·10 = 4.0.
        assert!((s.tsk(&[0.2, 0.6], &[0.0, 5.0, 10.0]).unwrap() - 4.0).abs() < 1e-12);
        // Minimum: w = (0.4, 0.6, 0.2, 0.2), Σ = 1.4; (0.8·5 + 0.2·10) / 1.4 = 30/7.
        let m = two_by_two(And::Minimum);
        assert!((m.tsk(&[0.2, 0.6], &[0.0, 5.0, 10.0]).unwrap() - 30.0 / 7.0).abs() < 1e-12);
        // Outside every set no rule fires.
        assert_eq!(s.tsk(&[5.0, 5.0], &[0.0, 5.0, 10.0]), None);
    }

    #[test]
    fn mamdani_by_hand() {
        // One input, two rules with symmetric output sets: equal strengths give the middle.
        let low = Membership::Triangular { a: -1.0, b: 0.0, c: 1.0 };
        let high = Membership::Triangular { a: 0.0, b: 1.0, c: 2.0 };
        let s = FuzzySystem {
            inputs: vec![vec![low, high]],
            rules: vec![
                Rule { antecedent: vec![Some(0)], consequent: 0 },
                Rule { antecedent: vec![Some(1)], consequent: 1 },
            ],
            and: And::Minimum,
        };
        let out = [
            Membership::Triangular { a: 0.0, b: 2.0, c: 4.0 },
            Membership::Triangular { a: 6.0, b: 8.0, c: 10.0 },
        ];
        let mid = s.mamdani(&[0.5], &out, 0.0, 10.0, 10_000).unwrap();
        assert!((mid - 5.0).abs() < 1e-9, "{mid}");
        // Only the first rule fires at x = 0: the centroid of the first output set, 2.
        let first = s.mamdani(&[0.0], &out, 0.0, 10.0, 10_000).unwrap();
        assert!((first - 2.0).abs() < 1e-6, "{first}");
        // x = 0.25: clipped at 0.75 and 0.25; by hand the centroid is
        // (2·A₁ + 8·A₂)/(A₁ + A₂), with Aᵢ the clipped areas 4h − 2h² = 1.875 and 0.875.
        let c = s.mamdani(&[0.25], &out, 0.0, 10.0, 100_000).unwrap();
        let expect = (2.0 * 1.875 + 8.0 * 0.875) / (1.875 + 0.875);
        assert!((c - expect).abs() < 1e-4, "{c} vs {expect}");
    }
}
