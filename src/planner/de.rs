//! Differential evolution (algorithm 1 of the seed paper) for black-box problems that report a
//! violation per priority level and a joint energy: rand/1/bin, best/1/bin, current-to-best/1/bin
//! and the self-adaptive jDE, a Latin-hypercube start, midpoint-to-bound repair, and stops on a
//! generation limit, a time budget or the settling of the best feasible energy.
//!
//! Generations are synchronous: every trial of generation g is built from the population of
//! generation g only, from a random stream that depends on (seed, generation, index) alone, and
//! selection runs sequentially afterwards. The result is therefore the same for a given seed
//! whatever the number of rayon threads. Nothing is allocated per fitness evaluation: population,
//! trials, evaluations and one scratch per rayon worker are allocated once per run.
use std::fmt;
use std::str::FromStr;
use std::sync::{Mutex, TryLockError};
use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fitness::{is_feasible, FitnessKind};

/// Number of priority levels a problem may report (the paper has 7; landing error etc. may add more).
pub const MAX_LEVELS: usize = 12;

/// What one evaluation of a candidate reports. Preallocated by the caller; no allocation inside.
#[derive(Clone, Copy, Debug, Default)]
pub struct Evaluation {
    /// Violation amount per priority level, in that level's physical unit (0 = satisfied), level 0
    /// is the highest priority. Only the first `n_levels` entries are meaningful.
    pub violation: [f64; MAX_LEVELS],
    pub n_levels: usize,
    /// Joint energy integral |tau * qdot| dt over all joints, J (meaningful when feasible, but always filled if computed).
    pub energy_j: f64,
    /// Levels not evaluated because an earlier one failed (the cheap-levels-first shortcut) are
    /// marked by `evaluated_levels < n_levels`.
    pub evaluated_levels: usize,
}

impl Evaluation {
    /// Every level evaluated and none violated.
    pub fn is_feasible(&self) -> bool {
        is_feasible(self)
    }

    /// The first violated (or unevaluated) level, `None` when feasible.
    pub fn first_violated(&self) -> Option<usize> {
        super::fitness::first_violated(self)
    }
}

/// A black-box problem for DE.
pub trait Objective: Sync {
    type Scratch: Send;
    fn dim(&self) -> usize;
    fn lower(&self) -> &[f64];
    fn upper(&self) -> &[f64];
    fn new_scratch(&self) -> Self::Scratch;
    /// `shortcut`: the fitness in use only needs levels up to the first violated one.
    fn evaluate(
        &self,
        x: &[f64],
        scratch: &mut Self::Scratch,
        shortcut: bool,
        out: &mut Evaluation,
    );

    /// [`Self::evaluate`] for a trial that only matters if it beats its parent. `reject(partial)`
    /// gets evaluations in which every level and the energy is a lower bound of its final value
    /// (every fitness variant is monotone in them: the property test
    /// `partial_evaluations_bound_the_fitness_from_below` in `fitness.rs`); an objective may call
    /// it at checkpoints and stop when it returns true, and then returns true with `out` marked
    /// incomplete (`evaluated_levels < n_levels`). The default evaluates in full and never
    /// rejects.
    fn evaluate_or_reject(
        &self,
        x: &[f64],
        scratch: &mut Self::Scratch,
        shortcut: bool,
        reject: &dyn Fn(&Evaluation) -> bool,
        out: &mut Evaluation,
    ) -> bool {
        let _ = reject;
        self.evaluate(x, scratch, shortcut, out);
        false
    }
}

/// Mutation strategy (all with binomial crossover).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Strategy {
    /// `v = x_r1 + F (x_r2 - x_r3)`.
    #[serde(rename = "rand1bin")]
    RandOneBin,
    /// `v = x_best + F (x_r1 - x_r2)`.
    #[serde(rename = "best1bin")]
    BestOneBin,
    /// `v = x_i + F (x_best - x_i) + F (x_r1 - x_r2)`.
    #[serde(rename = "current-to-best1bin")]
    CurrentToBestOneBin,
    /// jDE (Brest et al. 2006): rand/1/bin with a per-individual F and CR, regenerated with
    /// probability 0.1 each before building the trial, kept when the trial survives.
    #[serde(rename = "jde")]
    JDE,
}

/// An unknown `--strategy` name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown DE strategy `{0}` (expected one of rand1bin, best1bin, current-to-best1bin, jde)")]
pub struct UnknownStrategy(pub String);

impl Strategy {
    pub const ALL: [Strategy; 4] = [
        Strategy::RandOneBin,
        Strategy::BestOneBin,
        Strategy::CurrentToBestOneBin,
        Strategy::JDE,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::RandOneBin => "rand1bin",
            Strategy::BestOneBin => "best1bin",
            Strategy::CurrentToBestOneBin => "current-to-best1bin",
            Strategy::JDE => "jde",
        }
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Strategy {
    type Err = UnknownStrategy;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Strategy::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownStrategy(s.to_string()))
    }
}

/// Number of generations over which the best feasible energy must improve by more than
/// `DeSettings::energy_tol_j` for the run to go on (the default of
/// `DeSettings::energy_settle_window`).
pub const ENERGY_SETTLE_WINDOW: usize = 30;

fn default_energy_settle_window() -> usize {
    ENERGY_SETTLE_WINDOW
}

/// jDE constants (Brest et al. 2006).
const JDE_TAU_F: f64 = 0.1;
const JDE_TAU_CR: f64 = 0.1;
const JDE_F_LOW: f64 = 0.1;
const JDE_F_RANGE: f64 = 0.9;

/// Settings of one DE run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeSettings {
    pub strategy: Strategy,
    /// Number of individuals (at least 4; fewer is raised to 4).
    pub population: usize,
    /// Differential weight F (initial F of every individual for jDE).
    pub f: f64,
    /// Crossover probability CR (initial CR of every individual for jDE).
    pub cr: f64,
    /// Generations after the initial population.
    pub max_generations: usize,
    /// Wall-clock budget, checked after each generation.
    pub time_budget: Option<Duration>,
    /// Stop when the best feasible energy improved by less than this (J) over the last
    /// `energy_settle_window` generations. An absolute tolerance on purpose: the tiered fitness
    /// jumps by powers of ten, which breaks rules based on the relative spread of the population.
    pub energy_tol_j: Option<f64>,
    /// The generations the settling rule of `energy_tol_j` looks back over (at least 1).
    #[serde(default = "default_energy_settle_window")]
    pub energy_settle_window: usize,
    pub seed: u64,
    /// Latin-hypercube initial population instead of independent uniform samples.
    pub latin_hypercube: bool,
    pub fitness: FitnessKind,
    /// Start near a known design instead of across the bounds (refinement, replanning): the
    /// first individual is the centre, the others are spread around it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<WarmStart>,
}

/// A warm start of DE: a design and how far around it the initial population spreads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    pub centre: Vec<f64>,
    /// Half-width of the initial box around the centre as a fraction of each variable's range.
    pub spread: f64,
}

impl Default for DeSettings {
    fn default() -> Self {
        DeSettings {
            strategy: Strategy::RandOneBin,
            population: 112,
            f: 0.7,
            cr: 0.9,
            max_generations: 500,
            time_budget: None,
            energy_tol_j: Some(0.01),
            energy_settle_window: ENERGY_SETTLE_WINDOW,
            seed: 1,
            latin_hypercube: true,
            fitness: FitnessKind::PriorityCumulative,
            warm_start: None,
        }
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    MaxGenerations,
    TimeBudget,
    EnergySettled,
    /// The problem has no dimension or inconsistent bounds; nothing was evaluated.
    InvalidProblem,
}

/// The state of the population after one generation (generation 0 is the initial population).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    pub generation: usize,
    pub best_fitness: f64,
    /// Energy of the best individual, J (NaN-free only if the problem filled it).
    pub best_energy_j: f64,
    pub feasible_count: usize,
    /// Evaluations so far.
    pub evaluations: u64,
}

/// Outcome of one DE run.
#[derive(Clone, Debug)]
pub struct DeResult {
    pub best_x: Vec<f64>,
    pub best_eval: Evaluation,
    pub best_fitness: f64,
    /// Generations run after the initial population.
    pub generations: usize,
    pub evaluations: u64,
    /// Trial evaluations stopped early because a partial result already ranked the trial behind
    /// its parent (counted in `evaluations`; the selection is exactly the full evaluation's).
    pub rejected_early: u64,
    /// Evaluations made up to and including the first feasible one (in index order within its
    /// generation, so it does not depend on the thread count).
    pub evaluations_to_first_feasible: Option<u64>,
    pub generation_of_first_feasible: Option<usize>,
    pub history: Vec<GenerationRecord>,
    pub wall_time: Duration,
    pub stop_reason: StopReason,
}

impl DeResult {
    pub fn feasible(&self) -> bool {
        self.best_eval.is_feasible()
    }
}

/// Small counter-seeded generator (xoshiro256++ seeded through SplitMix64) so that each
/// (seed, generation, individual) owns an independent reproducible stream without allocation.
#[derive(Clone, Debug)]
pub struct StreamRng {
    s: [u64; 4],
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl StreamRng {
    /// The stream of one (seed, a, b) triple.
    pub fn new(seed: u64, a: u64, b: u64) -> Self {
        let mut st = seed;
        let k0 = splitmix64(&mut st);
        let mut st = k0 ^ a.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let k1 = splitmix64(&mut st);
        let mut st = k1 ^ b.wrapping_mul(0xABC9_8388_FB8F_AC03);
        let mut s = [0u64; 4];
        for w in &mut s {
            *w = splitmix64(&mut st);
        }
        StreamRng { s }
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in [0, n), n > 0 (Lemire's multiply-shift; its bias is below 2^-40 here).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

/// Stream tags: generation numbers use the low values, the start uses tags no run reaches.
const TAG_INIT: u64 = u64::MAX;

/// Per-individual control parameters (constant unless jDE).
#[derive(Clone, Copy, Debug)]
struct Control {
    f: f64,
    cr: f64,
}

/// Run DE on `obj`.
pub fn optimize<O: Objective>(obj: &O, settings: &DeSettings) -> DeResult {
    let start = Instant::now();
    let dim = obj.dim();
    let (lower, upper) = (obj.lower(), obj.upper());
    let np = settings.population.max(4);
    let invalid = dim == 0
        || lower.len() != dim
        || upper.len() != dim
        || lower
            .iter()
            .zip(upper)
            .any(|(l, u)| !(l.is_finite() && u.is_finite() && l <= u));
    if invalid {
        return DeResult {
            best_x: Vec::new(),
            best_eval: Evaluation::default(),
            best_fitness: f64::INFINITY,
            generations: 0,
            evaluations: 0,
            rejected_early: 0,
            evaluations_to_first_feasible: None,
            generation_of_first_feasible: None,
            history: Vec::new(),
            wall_time: start.elapsed(),
            stop_reason: StopReason::InvalidProblem,
        };
    }
    let fitness = settings.fitness;
    let shortcut = fitness.shortcut();

    // One scratch per worker of the pool we run in; indexed by the worker's index.
    let workers = rayon::current_num_threads().max(1);
    let scratches: Vec<Mutex<O::Scratch>> = (0..workers)
        .map(|_| Mutex::new(obj.new_scratch()))
        .collect();

    let mut pop = vec![0.0; np * dim];
    initial_population(&mut pop, np, lower, upper, settings);
    let mut pop_eval = vec![Evaluation::default(); np];
    let mut pop_fit = vec![0.0; np];
    let mut trial = vec![0.0; np * dim];
    let mut trial_eval = vec![Evaluation::default(); np];
    let mut trial_fit = vec![0.0; np];
    let mut trial_rejected = vec![false; np];
    let mut rejected_total = 0u64;
    let init_control = Control {
        f: settings.f,
        cr: settings.cr,
    };
    let mut control = vec![init_control; np];
    let mut trial_control = vec![init_control; np];

    evaluate_all(
        obj,
        &scratches,
        &pop,
        dim,
        shortcut,
        fitness,
        &mut pop_eval,
        &mut pop_fit,
    );
    let mut evaluations = np as u64;
    let mut evaluations_to_first_feasible = pop_eval
        .iter()
        .position(|e| e.is_feasible())
        .map(|i| i as u64 + 1);
    let mut generation_of_first_feasible = evaluations_to_first_feasible.map(|_| 0);

    let mut history = Vec::with_capacity(settings.max_generations.min(100_000) + 1);
    let mut best = argmin(&pop_fit);
    history.push(record(0, best, &pop_fit, &pop_eval, evaluations));
    // Best feasible energy after each generation, for the settling rule.
    let mut best_feasible_energy = Vec::with_capacity(history.capacity());
    best_feasible_energy.push(best_feasible(&pop_eval));

    let mut generation = 0;
    let mut stop_reason = StopReason::MaxGenerations;
    while generation < settings.max_generations {
        if let Some(budget) = settings.time_budget {
            if start.elapsed() >= budget {
                stop_reason = StopReason::TimeBudget;
                break;
            }
        }
        generation += 1;
        let gen_tag = generation as u64;
        {
            let pop_ref = &pop;
            let pop_fit_ref = &pop_fit;
            let control_ref = &control;
            let scratches_ref = &scratches;
            trial
                .par_chunks_mut(dim)
                .zip(trial_eval.par_iter_mut())
                .zip(trial_fit.par_iter_mut())
                .zip(trial_control.par_iter_mut())
                .zip(trial_rejected.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((((u, out), fit), ctl), cut))| {
                    let mut rng = StreamRng::new(settings.seed, gen_tag, i as u64);
                    *ctl = next_control(settings.strategy, control_ref[i], &mut rng);
                    build_trial(
                        settings.strategy,
                        pop_ref,
                        dim,
                        np,
                        i,
                        best,
                        *ctl,
                        lower,
                        upper,
                        &mut rng,
                        u,
                    );
                    // The trial replaces its parent only if its fitness is <= the parent's;
                    // every fitness is monotone in the violations and the energy, so a partial
                    // evaluation already above the parent decides the selection exactly as the
                    // full one would.
                    *cut = evaluate_one(
                        obj,
                        scratches_ref,
                        u,
                        shortcut,
                        fitness,
                        Some(pop_fit_ref[i]),
                        out,
                        fit,
                    );
                });
        }
        rejected_total += trial_rejected.iter().filter(|&&r| r).count() as u64;
        if evaluations_to_first_feasible.is_none() {
            if let Some(i) = trial_eval.iter().position(|e| e.is_feasible()) {
                evaluations_to_first_feasible = Some(evaluations + i as u64 + 1);
                generation_of_first_feasible = Some(generation);
            }
        }
        evaluations += np as u64;
        for i in 0..np {
            // `<=` lets the population drift across plateaus of equal fitness.
            if trial_fit[i] <= pop_fit[i] {
                pop[i * dim..(i + 1) * dim].copy_from_slice(&trial[i * dim..(i + 1) * dim]);
                pop_eval[i] = trial_eval[i];
                pop_fit[i] = trial_fit[i];
                control[i] = trial_control[i];
            }
        }
        best = argmin(&pop_fit);
        history.push(record(generation, best, &pop_fit, &pop_eval, evaluations));
        best_feasible_energy.push(best_feasible(&pop_eval));
        if let Some(tol) = settings.energy_tol_j {
            let window = settings.energy_settle_window.max(1);
            if generation >= window {
                let then = best_feasible_energy[generation - window];
                let now = best_feasible_energy[generation];
                if let (Some(then), Some(now)) = (then, now) {
                    if then - now < tol {
                        stop_reason = StopReason::EnergySettled;
                        break;
                    }
                }
            }
        }
    }

    DeResult {
        best_x: pop[best * dim..(best + 1) * dim].to_vec(),
        best_eval: pop_eval[best],
        best_fitness: pop_fit[best],
        generations: generation,
        evaluations,
        rejected_early: rejected_total,
        evaluations_to_first_feasible,
        generation_of_first_feasible,
        history,
        wall_time: start.elapsed(),
        stop_reason,
    }
}

/// Latin hypercube (one sample per stratum of every coordinate, strata permuted independently) or
/// independent uniform samples.
fn initial_population(
    pop: &mut [f64],
    np: usize,
    lower: &[f64],
    upper: &[f64],
    settings: &DeSettings,
) {
    let dim = lower.len();
    let mut perm: Vec<usize> = (0..np).collect();
    // A warm start shrinks each variable's box to the spread around the centre (inside the bounds).
    let warm = settings
        .warm_start
        .as_ref()
        .filter(|w| w.centre.len() == dim && w.spread.is_finite() && w.spread >= 0.0);
    let bounds = |j: usize| match warm {
        Some(w) => {
            let half = w.spread * (upper[j] - lower[j]);
            let c = w.centre[j].clamp(lower[j], upper[j]);
            ((c - half).max(lower[j]), (c + half).min(upper[j]))
        }
        None => (lower[j], upper[j]),
    };
    for j in 0..dim {
        let mut rng = StreamRng::new(settings.seed, TAG_INIT, j as u64);
        if settings.latin_hypercube {
            for (k, p) in perm.iter_mut().enumerate() {
                *p = k;
            }
            for k in (1..np).rev() {
                perm.swap(k, rng.below(k + 1));
            }
        }
        let (lo, hi) = bounds(j);
        let span = hi - lo;
        for i in 0..np {
            let unit = if settings.latin_hypercube {
                (perm[i] as f64 + rng.uniform()) / np as f64
            } else {
                rng.uniform()
            };
            pop[i * dim + j] = lo + unit * span;
        }
    }
    if let Some(w) = warm {
        for j in 0..dim {
            pop[j] = w.centre[j].clamp(lower[j], upper[j]);
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn evaluate_all<O: Objective>(
    obj: &O,
    scratches: &[Mutex<O::Scratch>],
    xs: &[f64],
    dim: usize,
    shortcut: bool,
    fitness: FitnessKind,
    evals: &mut [Evaluation],
    fits: &mut [f64],
) {
    xs.par_chunks(dim)
        .zip(evals.par_iter_mut())
        .zip(fits.par_iter_mut())
        .for_each(|((x, out), fit)| {
            evaluate_one(obj, scratches, x, shortcut, fitness, None, out, fit);
        });
}

/// Evaluates `x` with the scratch of the current rayon worker. If that scratch is busy (an
/// objective that itself uses rayon can let this worker steal another evaluation while it waits),
/// a fresh scratch is made rather than deadlocking; that is the only allocation path, and it does
/// not occur with objectives that do not nest rayon calls. With `parent` (a trial against its
/// parent's fitness) the objective may stop as soon as the trial is sure to lose; it then gets
/// fitness +inf and the function returns true.
#[allow(clippy::too_many_arguments)]
fn evaluate_one<O: Objective>(
    obj: &O,
    scratches: &[Mutex<O::Scratch>],
    x: &[f64],
    shortcut: bool,
    fitness: FitnessKind,
    parent: Option<f64>,
    out: &mut Evaluation,
    fit: &mut f64,
) -> bool {
    let run = |scratch: &mut O::Scratch, out: &mut Evaluation| match parent {
        Some(parent) => {
            let reject = |e: &Evaluation| fitness.scalar(e) > parent;
            obj.evaluate_or_reject(x, scratch, shortcut, &reject, out)
        }
        None => {
            obj.evaluate(x, scratch, shortcut, out);
            false
        }
    };
    let t = rayon::current_thread_index().unwrap_or(0) % scratches.len();
    let rejected = match scratches[t].try_lock() {
        Ok(mut guard) => run(&mut guard, out),
        Err(TryLockError::Poisoned(poisoned)) => run(&mut poisoned.into_inner(), out),
        Err(TryLockError::WouldBlock) => run(&mut obj.new_scratch(), out),
    };
    *fit = if rejected {
        f64::INFINITY
    } else {
        fitness.scalar(out)
    };
    rejected
}

fn next_control(strategy: Strategy, current: Control, rng: &mut StreamRng) -> Control {
    if strategy != Strategy::JDE {
        return current;
    }
    let (r1, r2, r3, r4) = (rng.uniform(), rng.uniform(), rng.uniform(), rng.uniform());
    Control {
        f: if r2 < JDE_TAU_F {
            JDE_F_LOW + r1 * JDE_F_RANGE
        } else {
            current.f
        },
        cr: if r4 < JDE_TAU_CR { r3 } else { current.cr },
    }
}

/// Distinct random indices different from `i` (and from each other).
fn pick(rng: &mut StreamRng, np: usize, i: usize, taken: &[usize]) -> usize {
    loop {
        let r = rng.below(np);
        if r != i && !taken.contains(&r) {
            return r;
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn build_trial(
    strategy: Strategy,
    pop: &[f64],
    dim: usize,
    np: usize,
    i: usize,
    best: usize,
    ctl: Control,
    lower: &[f64],
    upper: &[f64],
    rng: &mut StreamRng,
    u: &mut [f64],
) {
    let row = |k: usize| &pop[k * dim..(k + 1) * dim];
    let r1 = pick(rng, np, i, &[]);
    let r2 = pick(rng, np, i, &[r1]);
    let r3 = pick(rng, np, i, &[r1, r2]);
    let x = row(i);
    let j_rand = rng.below(dim);
    for j in 0..dim {
        if j != j_rand && rng.uniform() >= ctl.cr {
            u[j] = x[j];
            continue;
        }
        let v = match strategy {
            Strategy::RandOneBin | Strategy::JDE => row(r1)[j] + ctl.f * (row(r2)[j] - row(r3)[j]),
            Strategy::BestOneBin => row(best)[j] + ctl.f * (row(r1)[j] - row(r2)[j]),
            Strategy::CurrentToBestOneBin => {
                x[j] + ctl.f * (row(best)[j] - x[j]) + ctl.f * (row(r1)[j] - row(r2)[j])
            }
        };
        // Midpoint-to-bound repair: halfway between the target's coordinate and the violated
        // bound, which keeps the trial inside and near where the population already is.
        u[j] = if v < lower[j] {
            0.5 * (x[j] + lower[j])
        } else if v > upper[j] {
            0.5 * (x[j] + upper[j])
        } else if v.is_nan() {
            x[j]
        } else {
            v
        };
    }
}

fn argmin(fit: &[f64]) -> usize {
    let mut best = 0;
    for (i, &f) in fit.iter().enumerate() {
        if f < fit[best] {
            best = i;
        }
    }
    best
}

fn best_feasible(evals: &[Evaluation]) -> Option<f64> {
    evals
        .iter()
        .filter(|e| e.is_feasible() && e.energy_j.is_finite())
        .map(|e| e.energy_j)
        .reduce(f64::min)
}

fn record(
    generation: usize,
    best: usize,
    fit: &[f64],
    evals: &[Evaluation],
    evaluations: u64,
) -> GenerationRecord {
    GenerationRecord {
        generation,
        best_fitness: fit[best],
        best_energy_j: evals[best].energy_j,
        feasible_count: evals.iter().filter(|e| e.is_feasible()).count(),
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// An unconstrained objective `f(x)` reported as the energy; counts calls outside the box.
    struct Unconstrained {
        lower: Vec<f64>,
        upper: Vec<f64>,
        f: fn(&[f64]) -> f64,
        out_of_bounds: AtomicUsize,
    }

    impl Unconstrained {
        fn new(lower: f64, upper: f64, dim: usize, f: fn(&[f64]) -> f64) -> Self {
            Unconstrained {
                lower: vec![lower; dim],
                upper: vec![upper; dim],
                f,
                out_of_bounds: AtomicUsize::new(0),
            }
        }
    }

    impl Objective for Unconstrained {
        type Scratch = ();
        fn dim(&self) -> usize {
            self.lower.len()
        }
        fn lower(&self) -> &[f64] {
            &self.lower
        }
        fn upper(&self) -> &[f64] {
            &self.upper
        }
        fn new_scratch(&self) {}
        fn evaluate(&self, x: &[f64], _: &mut (), _: bool, out: &mut Evaluation) {
            if x.iter()
                .zip(&self.lower)
                .zip(&self.upper)
                .any(|((v, l), u)| v < l || v > u)
            {
                self.out_of_bounds.fetch_add(1, Ordering::Relaxed);
            }
            *out = Evaluation {
                energy_j: (self.f)(x),
                ..Evaluation::default()
            };
        }
    }

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    fn sphere_at_1_25(x: &[f64]) -> f64 {
        x.iter().map(|v| (v - 1.25).powi(2)).sum()
    }

    fn sphere_at_7(x: &[f64]) -> f64 {
        x.iter().map(|v| (v - 7.0).powi(2)).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum()
    }

    /// Minimise x^2 + y^2 subject to x + y >= 1 (level 0) and, optionally, y >= 0.7 (level 1).
    /// Optima: 0.5 at (0.5, 0.5); with the second level 0.58 at (0.3, 0.7).
    struct Toy {
        second_level: bool,
    }

    impl Objective for Toy {
        type Scratch = u64;
        fn dim(&self) -> usize {
            2
        }
        fn lower(&self) -> &[f64] {
            &[-2.0, -2.0]
        }
        fn upper(&self) -> &[f64] {
            &[2.0, 2.0]
        }
        fn new_scratch(&self) -> u64 {
            0
        }
        fn evaluate(&self, x: &[f64], calls: &mut u64, shortcut: bool, out: &mut Evaluation) {
            *calls += 1;
            out.n_levels = if self.second_level { 2 } else { 1 };
            out.violation[0] = (1.0 - x[0] - x[1]).max(0.0);
            out.evaluated_levels = 1;
            if self.second_level && !(shortcut && out.violation[0] > 0.0) {
                out.violation[1] = (0.7 - x[1]).max(0.0);
                out.evaluated_levels = 2;
            }
            out.energy_j = x[0] * x[0] + x[1] * x[1];
        }
    }

    fn settings(
        strategy: Strategy,
        fitness: FitnessKind,
        population: usize,
        generations: usize,
    ) -> DeSettings {
        DeSettings {
            strategy,
            population,
            max_generations: generations,
            energy_tol_j: None,
            fitness,
            seed: 7,
            ..DeSettings::default()
        }
    }

    #[test]
    fn sphere_converges_for_every_strategy() {
        let sphere = Unconstrained::new(-5.0, 5.0, 8, sphere_at_1_25);
        for strategy in Strategy::ALL {
            let r = optimize(
                &sphere,
                &settings(strategy, FitnessKind::PriorityFirst, 40, 600),
            );
            assert!(r.best_fitness < 1e-8, "{strategy}: {}", r.best_fitness);
            for x in &r.best_x {
                assert!((x - 1.25).abs() < 1e-3, "{strategy}: {:?}", r.best_x);
            }
            assert_eq!(r.evaluations, 40 * 601);
            assert_eq!(r.stop_reason, StopReason::MaxGenerations);
        }
        assert_eq!(sphere.out_of_bounds.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn rosenbrock_converges() {
        let problem = Unconstrained::new(-2.048, 2.048, 4, rosenbrock);
        for strategy in [Strategy::RandOneBin, Strategy::JDE] {
            let r = optimize(&problem, &settings(strategy, FitnessKind::Flat, 40, 3000));
            assert!(
                r.best_fitness < 1e-6,
                "{strategy}: {} at {:?}",
                r.best_fitness,
                r.best_x
            );
            for x in &r.best_x {
                assert!((x - 1.0).abs() < 1e-2, "{strategy}: {:?}", r.best_x);
            }
        }
    }

    #[test]
    fn optimum_on_a_bound_is_reached_from_inside() {
        // Unconstrained minimum at 7, outside [-5, 5]: the answer is the bound, never beyond.
        let sphere = Unconstrained::new(-5.0, 5.0, 3, sphere_at_7);
        let r = optimize(
            &sphere,
            &settings(Strategy::BestOneBin, FitnessKind::Deb, 20, 300),
        );
        for x in &r.best_x {
            assert!(*x <= 5.0 && *x > 5.0 - 1e-6, "{:?}", r.best_x);
        }
        assert_eq!(sphere.out_of_bounds.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn constrained_toy_found_by_every_fitness() {
        for (second, optimum, at) in [(false, 0.5, [0.5, 0.5]), (true, 0.58, [0.3, 0.7])] {
            let toy = Toy {
                second_level: second,
            };
            for fitness in FitnessKind::ALL {
                let r = optimize(&toy, &settings(Strategy::RandOneBin, fitness, 30, 400));
                assert!(r.feasible(), "{fitness}");
                assert!(
                    (r.best_eval.energy_j - optimum).abs() < 1e-4,
                    "{fitness}: {}",
                    r.best_eval.energy_j
                );
                assert!(
                    (r.best_x[0] - at[0]).abs() < 1e-3 && (r.best_x[1] - at[1]).abs() < 1e-3,
                    "{fitness}"
                );
                assert_eq!(r.best_fitness, r.best_eval.energy_j);
                // A feasible trial always replaces an infeasible target, so the first generation
                // with a feasible member is the generation of the first feasible evaluation.
                let first_gen = r
                    .history
                    .iter()
                    .find(|h| h.feasible_count > 0)
                    .map(|h| h.generation);
                assert_eq!(first_gen, r.generation_of_first_feasible, "{fitness}");
                let evals = r.evaluations_to_first_feasible.unwrap();
                let g = r.generation_of_first_feasible.unwrap() as u64;
                assert!(
                    evals > g * 30 && evals <= (g + 1) * 30,
                    "{fitness}: {evals} in generation {g}"
                );
            }
        }
    }

    fn run_in_pool(threads: usize, s: &DeSettings) -> DeResult {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| optimize(&Toy { second_level: true }, s))
    }

    #[test]
    fn same_result_whatever_the_thread_count() {
        for strategy in Strategy::ALL {
            let s = DeSettings {
                energy_tol_j: Some(1e-9),
                ..settings(strategy, FitnessKind::PriorityFirst, 24, 200)
            };
            let one = run_in_pool(1, &s);
            let two = run_in_pool(2, &s);
            assert_eq!(one.best_x, two.best_x, "{strategy}");
            assert_eq!(one.history, two.history, "{strategy}");
            assert_eq!(
                one.evaluations_to_first_feasible,
                two.evaluations_to_first_feasible
            );
            assert_eq!(one.generations, two.generations);
            let other_seed = run_in_pool(
                2,
                &DeSettings {
                    seed: 8,
                    ..s.clone()
                },
            );
            assert_ne!(
                one.best_x, other_seed.best_x,
                "{strategy}: the seed must matter"
            );
        }
    }

    /// At the default window and at a shorter one: the run stops at the first generation whose
    /// best feasible energy gained less than the tolerance over the window, and the shorter
    /// window stops no later.
    #[test]
    fn stops_when_the_feasible_energy_settles() {
        let sphere = Unconstrained::new(-5.0, 5.0, 4, sphere);
        let mut stopped_at = Vec::new();
        for window in [ENERGY_SETTLE_WINDOW, 10] {
            let s = DeSettings {
                energy_tol_j: Some(1e-6),
                energy_settle_window: window,
                ..settings(Strategy::RandOneBin, FitnessKind::Deb, 30, 5000)
            };
            let r = optimize(&sphere, &s);
            assert_eq!(r.stop_reason, StopReason::EnergySettled, "window {window}");
            assert!(r.generations < 5000 && r.generations >= window);
            let h = &r.history;
            let drop = h[r.generations - window].best_energy_j - h[r.generations].best_energy_j;
            assert!(drop < 1e-6, "window {window}: {drop}");
            let drop_before =
                h[r.generations - 1 - window].best_energy_j - h[r.generations - 1].best_energy_j;
            assert!(
                drop_before >= 1e-6,
                "window {window}: should have stopped a generation earlier: {drop_before}"
            );
            stopped_at.push(r.generations);
        }
        assert!(stopped_at[1] <= stopped_at[0], "{stopped_at:?}");
    }

    #[test]
    fn zero_time_budget_stops_after_the_initial_population() {
        let s = DeSettings {
            time_budget: Some(Duration::ZERO),
            ..DeSettings::default()
        };
        let r = optimize(&Unconstrained::new(-5.0, 5.0, 3, sphere), &s);
        assert_eq!(r.stop_reason, StopReason::TimeBudget);
        assert_eq!((r.generations, r.evaluations, r.history.len()), (0, 112, 1));
    }

    #[test]
    fn latin_hypercube_fills_every_stratum_once() {
        let (np, lower, upper) = (17, [-1.0, 0.0, 10.0], [1.0, 0.5, 30.0]);
        let mut pop = vec![0.0; np * 3];
        initial_population(&mut pop, np, &lower, &upper, &DeSettings::default());
        for j in 0..3 {
            let mut seen = vec![0; np];
            for i in 0..np {
                let unit = (pop[i * 3 + j] - lower[j]) / (upper[j] - lower[j]);
                assert!((0.0..1.0).contains(&unit));
                seen[(unit * np as f64) as usize] += 1;
            }
            assert!(seen.iter().all(|&c| c == 1), "coordinate {j}: {seen:?}");
        }
    }

    #[test]
    fn invalid_problem_is_refused_without_evaluating() {
        let mut sphere = Unconstrained::new(-5.0, 5.0, 2, sphere);
        sphere.upper[1] = f64::NAN;
        let r = optimize(&sphere, &DeSettings::default());
        assert_eq!(r.stop_reason, StopReason::InvalidProblem);
        assert_eq!(r.evaluations, 0);
    }

    #[test]
    fn stream_rng_is_uniform_enough() {
        let mut rng = StreamRng::new(3, 4, 5);
        let n = 100_000;
        let mean = (0..n).map(|_| rng.uniform()).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        let mut counts = [0usize; 7];
        for _ in 0..70_000 {
            counts[rng.below(7)] += 1;
        }
        assert!(
            counts.iter().all(|&c| (9_500..10_500).contains(&c)),
            "{counts:?}"
        );
        assert_ne!(
            StreamRng::new(3, 4, 5).next_u64(),
            StreamRng::new(3, 4, 6).next_u64()
        );
    }

    #[test]
    fn strategy_names_round_trip() {
        for s in Strategy::ALL {
            assert_eq!(s.name().parse::<Strategy>(), Ok(s));
            assert_eq!(
                serde_json::to_string(&s).unwrap(),
                format!("\"{}\"", s.name())
            );
        }
        assert!("rand2bin".parse::<Strategy>().is_err());
    }
}
