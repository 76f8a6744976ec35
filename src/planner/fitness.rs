//! Fitness variants that turn one [`Evaluation`] (violation per priority level plus joint energy)
//! into the scalar DE minimises: the paper's priority hierarchy of equation (17) / algorithm 2 in
//! both of its readings, a flat penalty, and Deb's feasibility rules.
//!
//! Every variant maps a feasible candidate below [`INFEASIBLE_FLOOR`] and every infeasible one at or
//! above it, so any feasible candidate beats every infeasible one whatever the variant. The forms
//! and their derivation are in `docs/optimizer.md`.
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::de::{Evaluation, MAX_LEVELS};

/// The paper's constant beta of equation (17) (fitness units; the paper sets 10^3).
pub const BETA: f64 = 1.0e3;

/// Weight of the flat penalty: fitness units per unit of violation, where the unit is that level's
/// physical unit (N for contact force, N for the friction-cone excess, rad, rad/s, N m, m, ...).
pub const FLAT_WEIGHT_PER_UNIT: f64 = 1.0e3;

/// Every infeasible candidate scores at least this; every feasible one strictly less.
pub const INFEASIBLE_FLOOR: f64 = BETA / 2.0;

/// Feasible energies up to this value (J) are the fitness itself; above it the energy is squashed
/// monotonically into `[ENERGY_IDENTITY_MAX_J, INFEASIBLE_FLOOR)`. Jumps need tens of joules.
pub const ENERGY_IDENTITY_MAX_J: f64 = BETA / 4.0;

/// Per-level violations are squashed into `[0, VIOLATION_CAP)` before the powers of ten are applied,
/// which is what keeps the levels of the hierarchy from overlapping (see `docs/optimizer.md`).
pub const VIOLATION_CAP: f64 = 8.0 * BETA;

/// How a candidate's evaluation becomes the scalar that DE minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitnessKind {
    /// Paper, first reading: only the first violated level counts, `10^(L-1-i) (beta + v_i)`.
    PriorityFirst,
    /// Paper, second reading: every violated level adds its term `10^(L-1-i) (beta + v_i)`.
    #[serde(rename = "priority-sum")]
    PriorityCumulative,
    /// Energy plus `FLAT_WEIGHT_PER_UNIT` times the total violation (ranked behind feasible ones, and
    /// by the number of levels left unevaluated first).
    Flat,
    /// Deb's rules: feasible beats infeasible; infeasible by total violation; feasible by energy.
    Deb,
}

/// An unknown `--fitness` name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown fitness `{0}` (expected one of priority-first, priority-sum, flat, deb)")]
pub struct UnknownFitness(pub String);

impl FitnessKind {
    pub const ALL: [FitnessKind; 4] = [
        FitnessKind::PriorityFirst,
        FitnessKind::PriorityCumulative,
        FitnessKind::Flat,
        FitnessKind::Deb,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            FitnessKind::PriorityFirst => "priority-first",
            FitnessKind::PriorityCumulative => "priority-sum",
            FitnessKind::Flat => "flat",
            FitnessKind::Deb => "deb",
        }
    }

    /// Whether the objective may stop at the first violated level (only the first reading of the
    /// hierarchy ignores what comes after it).
    pub fn shortcut(self) -> bool {
        matches!(self, FitnessKind::PriorityFirst)
    }

    /// The scalar to minimise. Never NaN.
    pub fn scalar(self, eval: &Evaluation) -> f64 {
        match first_violated(eval) {
            None => feasible_scalar(eval.energy_j),
            Some(first) => {
                // A first level left unevaluated vouches for nothing: the worst violation.
                let evaluated = eval.evaluated_levels.min(levels(eval));
                let v_first = if first < evaluated {
                    level_violation(eval, first)
                } else {
                    f64::INFINITY
                };
                match self {
                    FitnessKind::PriorityFirst => level_term(first, v_first),
                    FitnessKind::PriorityCumulative => {
                        let mut sum = level_term(first, v_first);
                        // Unevaluated levels count as fully violated, so that skipping the
                        // later checks never pays (the first violated level still dominates).
                        for level in first + 1..levels(eval) {
                            let v = if level < evaluated {
                                level_violation(eval, level)
                            } else {
                                f64::INFINITY
                            };
                            if v > 0.0 {
                                sum += level_term(level, v);
                            }
                        }
                        sum
                    }
                    FitnessKind::Flat => {
                        let penalty = feasible_scalar(eval.energy_j)
                            + FLAT_WEIGHT_PER_UNIT * total_violation(eval);
                        penalty_tier(unevaluated_levels(eval), penalty)
                    }
                    FitnessKind::Deb => {
                        penalty_tier(unevaluated_levels(eval), total_violation(eval))
                    }
                }
            }
        }
    }

    /// Deb's comparison (and, for the scalar variants, the comparison of their scalars): true when
    /// `a` is strictly better than `b`.
    pub fn better(self, a: &Evaluation, b: &Evaluation) -> bool {
        self.scalar(a) < self.scalar(b)
    }
}

impl fmt::Display for FitnessKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for FitnessKind {
    type Err = UnknownFitness;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FitnessKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .or(match s {
                "priority-cumulative" => Some(FitnessKind::PriorityCumulative),
                _ => None,
            })
            .ok_or_else(|| UnknownFitness(s.to_string()))
    }
}

/// Number of levels that count: `n_levels`, capped at `MAX_LEVELS`.
fn levels(eval: &Evaluation) -> usize {
    eval.n_levels.min(MAX_LEVELS)
}

/// A level's violation as a non-negative number; NaN counts as infinitely violated.
fn level_violation(eval: &Evaluation, level: usize) -> f64 {
    let v = eval.violation[level];
    if v.is_nan() {
        f64::INFINITY
    } else {
        v.max(0.0)
    }
}

/// The first violated level, or `None` when the candidate is feasible. A level that was not
/// evaluated (shortcut) while no earlier one failed counts as violated, since nothing vouches for it.
pub fn first_violated(eval: &Evaluation) -> Option<usize> {
    let n = levels(eval);
    let evaluated = eval.evaluated_levels.min(n);
    (0..evaluated)
        .find(|&level| level_violation(eval, level) > 0.0)
        .or(if evaluated < n { Some(evaluated) } else { None })
}

/// Whether every level was evaluated and none is violated.
pub fn is_feasible(eval: &Evaluation) -> bool {
    first_violated(eval).is_none()
}

/// Sum of the violations of the evaluated levels, each in its own unit (may be infinite).
pub fn total_violation(eval: &Evaluation) -> f64 {
    let evaluated = eval.evaluated_levels.min(levels(eval));
    (0..evaluated)
        .map(|level| level_violation(eval, level))
        .sum()
}

/// Levels the problem did not evaluate (after a violated one, or because they are undefined, like
/// a trajectory's constraints when the candidate never touches down).
pub fn unevaluated_levels(eval: &Evaluation) -> usize {
    levels(eval) - eval.evaluated_levels.min(levels(eval))
}

/// Infeasible scalar of the flat and Deb variants: `INFEASIBLE_FLOOR + TIER (u + p / (p + P0))`.
/// The summed penalty `p` cannot see constraints that were never evaluated, so without the tier a
/// candidate that skips most levels (no touchdown, hence no trajectory to check) would look better
/// than one that lands and violates a little everywhere. Candidates with fewer unevaluated levels
/// `u` therefore come first; within a tier the order is exactly that of `p`, since
/// `p / (p + P0)` is strictly increasing and DE's selection only compares.
fn penalty_tier(unevaluated: usize, penalty: f64) -> f64 {
    const TIER: f64 = BETA;
    const P0: f64 = 10.0 * BETA;
    let p = if penalty.is_nan() {
        f64::INFINITY
    } else {
        penalty.max(0.0)
    };
    let within = if p.is_infinite() { 1.0 } else { p / (p + P0) };
    INFEASIBLE_FLOOR + TIER * (unevaluated as f64 + within)
}

/// `10^(MAX_LEVELS-1-level) (beta + squash(v))`: level 0, the highest priority, weighs most.
fn level_term(level: usize, violation: f64) -> f64 {
    let exponent = (MAX_LEVELS - 1 - level.min(MAX_LEVELS - 1)) as i32;
    10f64.powi(exponent) * (BETA + squash_violation(violation))
}

/// Monotone map of `[0, inf]` onto `[0, VIOLATION_CAP]`, with slope 1 at 0 so that small violations
/// keep their physical size.
fn squash_violation(v: f64) -> f64 {
    if v.is_infinite() {
        VIOLATION_CAP
    } else {
        VIOLATION_CAP * v / (v + VIOLATION_CAP)
    }
}

/// Energy as the fitness of a feasible candidate: the energy itself up to
/// `ENERGY_IDENTITY_MAX_J`, then `c1 - a^2 / e` (C1-continuous) which stays below the infeasible
/// floor for any energy. NaN or negative energies are treated as the worst and the least.
pub fn feasible_scalar(energy_j: f64) -> f64 {
    const A: f64 = ENERGY_IDENTITY_MAX_J;
    if energy_j.is_nan() {
        return INFEASIBLE_FLOOR * (1.0 - f64::EPSILON);
    }
    let e = energy_j.max(0.0);
    if e <= A {
        e
    } else {
        // c1 = 2A keeps value and slope continuous at e = A; 2A equals the infeasible floor, and the
        // value only approaches it, clamped one ulp below for infinite energies.
        (2.0 * A - A * A / e).min(INFEASIBLE_FLOOR * (1.0 - f64::EPSILON))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn eval_with(violations: &[f64], evaluated: usize, energy_j: f64) -> Evaluation {
        let mut e = Evaluation {
            n_levels: violations.len(),
            evaluated_levels: evaluated,
            energy_j,
            ..Evaluation::default()
        };
        e.violation[..violations.len()].copy_from_slice(violations);
        e
    }

    #[test]
    fn names_round_trip() {
        for kind in FitnessKind::ALL {
            assert_eq!(kind.name().parse::<FitnessKind>(), Ok(kind));
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{}\"", kind.name()));
        }
        assert!("priority".parse::<FitnessKind>().is_err());
    }

    #[test]
    fn feasible_fitness_is_the_energy() {
        let e = eval_with(&[0.0; 7], 7, 31.5);
        for kind in FitnessKind::ALL {
            assert_eq!(kind.scalar(&e), 31.5);
        }
    }

    #[test]
    fn priority_first_ignores_later_levels_and_orders_levels() {
        let a = eval_with(&[0.0, 2.0, 0.0], 3, 10.0);
        let b = eval_with(&[0.0, 2.0, 500.0], 3, 10.0);
        let k = FitnessKind::PriorityFirst;
        assert_eq!(k.scalar(&a), k.scalar(&b));
        assert!(
            FitnessKind::PriorityCumulative.scalar(&a) < FitnessKind::PriorityCumulative.scalar(&b)
        );
        // A huge violation at level 1 is still better than a tiny one at level 0.
        let worse = eval_with(&[1e-6, 0.0, 0.0], 3, 10.0);
        let c = eval_with(&[0.0, 1e9, 0.0], 3, 10.0);
        assert!(k.scalar(&c) < k.scalar(&worse));
        assert!(
            FitnessKind::PriorityCumulative.scalar(&c)
                < FitnessKind::PriorityCumulative.scalar(&worse)
        );
    }

    #[test]
    fn unevaluated_levels_are_not_feasible() {
        let e = eval_with(&[0.0, 0.0, 0.0], 2, 5.0);
        assert!(!is_feasible(&e));
        assert_eq!(first_violated(&e), Some(2));
    }

    #[test]
    fn a_nan_level_is_violated() {
        // `violation > 0.0` is false for NaN: the one first-violated level must not count it met.
        let e = eval_with(&[0.0, f64::NAN, 0.0], 3, 5.0);
        assert_eq!(first_violated(&e), Some(1));
        assert!(!is_feasible(&e));
    }

    #[test]
    fn unevaluated_levels_never_pay() {
        // Lands and violates a lot at every level, against one that fails the first level a little
        // and leaves the rest unevaluated.
        let landed = eval_with(&[0.0, 50.0, 80.0, 900.0], 4, 300.0);
        let skipped = eval_with(&[0.01, 0.0, 0.0, 0.0], 1, 0.0);
        for kind in [FitnessKind::Flat, FitnessKind::Deb] {
            assert!(kind.better(&landed, &skipped), "{kind}");
        }
        let k = FitnessKind::PriorityCumulative;
        let evaluated = eval_with(&[0.5, 50.0, 80.0, 900.0], 4, 300.0);
        let skipped = eval_with(&[0.5, 0.0, 0.0, 0.0], 1, 0.0);
        assert!(k.better(&evaluated, &skipped));
        // Within a tier the flat order is that of E + w * total violation: 1100 < 1200 < 2010.
        let a = eval_with(&[0.0, 2.0], 2, 10.0);
        let b = eval_with(&[0.0, 1.0], 2, 200.0);
        let c = eval_with(&[0.0, 1.0], 2, 100.0);
        assert!(FitnessKind::Flat.better(&c, &b) && FitnessKind::Flat.better(&b, &a));
        assert!(FitnessKind::Deb.better(&c, &a) && !FitnessKind::Deb.better(&c, &b));
    }

    fn arb_eval() -> impl Strategy<Value = Evaluation> {
        (1usize..=MAX_LEVELS)
            .prop_flat_map(|n| {
                (
                    Just(n),
                    proptest::collection::vec(
                        prop_oneof![
                            3 => Just(0.0),
                            3 => 0.0..10.0f64,
                            2 => 0.0..1e9f64,
                            1 => Just(f64::INFINITY),
                            1 => Just(f64::NAN),
                            1 => -5.0..0.0f64,
                            1 => 1e-300..1e-290f64,
                        ],
                        n,
                    ),
                    0..=n,
                    prop_oneof![
                        0.0..300.0f64,
                        0.0..1e12f64,
                        Just(f64::INFINITY),
                        Just(f64::NAN)
                    ],
                )
            })
            .prop_map(|(n, v, evaluated, energy_j)| {
                let mut e = Evaluation {
                    n_levels: n,
                    evaluated_levels: evaluated,
                    energy_j,
                    ..Evaluation::default()
                };
                e.violation[..n].copy_from_slice(&v);
                e
            })
    }

    proptest! {
        #[test]
        fn any_feasible_beats_every_infeasible(a in arb_eval(), b in arb_eval()) {
            for kind in FitnessKind::ALL {
                let (sa, sb) = (kind.scalar(&a), kind.scalar(&b));
                prop_assert!(!sa.is_nan() && !sb.is_nan());
                if is_feasible(&a) && !is_feasible(&b) {
                    prop_assert!(sa < sb, "{kind}: feasible {sa} vs infeasible {sb}");
                    prop_assert!(kind.better(&a, &b));
                }
            }
        }

        #[test]
        fn priority_levels_are_lexicographic(a in arb_eval(), b in arb_eval()) {
            // Both readings: failing an earlier level is worse than anything failing a later one.
            if let (Some(fa), Some(fb)) = (first_violated(&a), first_violated(&b)) {
                if fa < fb {
                    for kind in [FitnessKind::PriorityFirst, FitnessKind::PriorityCumulative] {
                        prop_assert!(kind.scalar(&b) < kind.scalar(&a), "{kind}");
                    }
                }
            }
        }

        #[test]
        fn feasible_ranked_by_energy(e1 in 0.0..1e15f64, e2 in 0.0..1e15f64) {
            let a = eval_with(&[0.0; 4], 4, e1);
            let b = eval_with(&[0.0; 4], 4, e2);
            for kind in FitnessKind::ALL {
                if e1 < e2 {
                    prop_assert!(kind.scalar(&a) <= kind.scalar(&b));
                }
            }
        }

        /// The early rejection in DE relies on this: a partial evaluation (each level's
        /// violation and the energy at most their final values, every level counted as
        /// evaluated) never scores above the full one, in every variant.
        #[test]
        fn partial_evaluations_bound_the_fitness_from_below(
            n in 1usize..=MAX_LEVELS,
            v in proptest::collection::vec(prop_oneof![2 => Just(0.0), 3 => 0.0..10.0f64, 1 => 0.0..1e9f64], MAX_LEVELS),
            frac in proptest::collection::vec(prop_oneof![1 => Just(0.0), 1 => Just(1.0), 2 => 0.0..1.0f64], MAX_LEVELS),
            energy in prop_oneof![0.0..300.0f64, 0.0..1e12f64],
            energy_frac in 0.0..=1.0f64,
        ) {
            let full = eval_with(&v[..n], n, energy);
            let partial_v: Vec<f64> = v[..n].iter().zip(&frac).map(|(a, f)| a * f).collect();
            let partial = eval_with(&partial_v, n, energy * energy_frac);
            for kind in FitnessKind::ALL {
                let (p, f) = (kind.scalar(&partial), kind.scalar(&full));
                prop_assert!(p <= f, "{kind}: partial {p} > full {f}");
            }
        }

        #[test]
        fn deb_ranks_infeasible_by_total_violation(v1 in 1e-3..1e6f64, v2 in 1e-3..1e6f64) {
            let a = eval_with(&[v1, 0.0], 2, 1.0);
            let b = eval_with(&[0.0, v2], 2, 1.0);
            prop_assert_eq!(FitnessKind::Deb.better(&a, &b), v1 < v2);
        }
    }
}
