//! Latency of planning between library entries (`library::runtime::replan`, what `cheetah-jump
//! --library` runs on its worker thread for a request between entries) against the cold plan of
//! the same request (`planner::plan::plan` with the planner's default settings, as `jump-library
//! plan` starts it), in the same run. The requests lie between neighbouring entries of each motion
//! (no obstacles): for every entry and its nearest other entry of the same motion, the
//! points at 1/3, 1/2 and 2/3 of the way, kept when the decision (`runtime::decide`) is to plan.
//! docs/benchmarks.md, "Planning between library entries", has the figures:
//!
//!     cargo run --release --example replan_latency -- --library DIR [--threads 2] [--json]
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;

use cheetah_jump::library::runtime::{
    decide, replan, Decision, PlayOptions, ReplanSettings, RequestQuery,
};
use cheetah_jump::library::select::distance;
use cheetah_jump::library::Library;
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::plan;
use cheetah_jump::planner::task::Obstacle;
use cheetah_jump::robot::RobotDescription;

#[derive(Parser, Debug)]
#[command(
    about = "Median and p99 wall time of planning between library entries against the cold plan of the same requests"
)]
struct Args {
    /// Library directory (jump-library build).
    #[arg(long)]
    library: PathBuf,
    /// Threads of the planner's pool (both the replan and the cold plan), 1 to 64.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u16).range(1..=64))]
    threads: u16,
    /// Replans of every request, with DE seeds 1..=N.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=100))]
    seeds: u64,
    /// Skip the cold plans (they take about a second each).
    #[arg(long)]
    no_cold: bool,
    /// The replanner's DE population, generations and warm-start spread (defaults: the node's,
    /// `ReplanSettings::default`).
    #[arg(long)]
    population: Option<usize>,
    #[arg(long)]
    generations: Option<usize>,
    #[arg(long)]
    spread: Option<f64>,
    /// Also write each request's seed-1 replan (without the controller's feed-forward
    /// compensation, as `jump-library plan` writes a plan) to DIR/<task>.traj.json, for
    /// `jump-library verify --trajectory` to prove in the closed loop.
    #[arg(long, value_name = "DIR")]
    save: Option<PathBuf>,
    /// One JSON object on stdout.
    #[arg(long)]
    json: bool,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn main() -> Result<()> {
    let a = Args::parse();
    let library =
        Library::load(&a.library).with_context(|| format!("--library {}", a.library.display()))?;
    let robot = RobotDescription::resolve(&library.index.robot)
        .with_context(|| format!("robot `{}` of the library", library.index.robot))?;
    let mut settings = ReplanSettings {
        threads: a.threads.into(),
        ..ReplanSettings::default()
    };
    if let Some(p) = a.population {
        settings.population = p;
    }
    if let Some(g) = a.generations {
        settings.max_generations = g;
    }
    if let Some(s) = a.spread {
        settings.spread = s;
    }
    let opts = PlayOptions {
        replan: Some(settings.clone()),
        ..PlayOptions::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build()?;
    let entries = &library.index.entries;
    let no_obstacle = Obstacle {
        start_m: 0.0,
        end_m: 0.0,
        height_m: 0.0,
        margin_m: 0.0,
    };
    let mut requests: Vec<RequestQuery> = Vec::new();
    let mut pairs = std::collections::BTreeSet::new();
    for (i, e) in entries.iter().enumerate() {
        if !e.ground_obstacles.is_empty() || !e.aerial_obstacles.is_empty() {
            continue;
        }
        let q0 = RequestQuery {
            motion: e.motion,
            dx_m: e.dx_m,
            dy_m: e.dy_m,
            dz_m: e.dz_m,
            rotation_deg: e.rotation_deg,
            ground_obstacles: [no_obstacle; 4],
            num_obstacles: 0,
        };
        let neighbour = entries
            .iter()
            .enumerate()
            .filter(|(j, o)| {
                *j != i
                    && o.motion == e.motion
                    && o.ground_obstacles.is_empty()
                    && o.aerial_obstacles.is_empty()
            })
            .min_by(|(_, x), (_, y)| distance(&q0.query(), x).total_cmp(&distance(&q0.query(), y)));
        let Some((j, o)) = neighbour else { continue };
        // Each pair once.
        if !pairs.insert((i.min(j), i.max(j))) {
            continue;
        }
        for f in [1.0 / 3.0, 0.5, 2.0 / 3.0] {
            let q = RequestQuery {
                dx_m: e.dx_m + f * (o.dx_m - e.dx_m),
                dy_m: e.dy_m + f * (o.dy_m - e.dy_m),
                dz_m: e.dz_m + f * (o.dz_m - e.dz_m),
                rotation_deg: e.rotation_deg + f * (o.rotation_deg - e.rotation_deg),
                ..q0
            };
            if matches!(decide(&library, &q, &opts), Decision::Plan { .. }) {
                requests.push(q);
            }
        }
    }
    let mut replan_s = Vec::new();
    let mut replan_ok = 0usize;
    let mut cold_s = Vec::new();
    let mut cold_ok = 0usize;
    // Energy of the first successful replan over the cold plan's, per request.
    let mut energy_ratio = Vec::new();
    let mut rows = Vec::new();
    for q in &requests {
        let Decision::Plan { entry, distance } = decide(&library, q, &opts) else {
            continue;
        };
        let mut times = Vec::new();
        let mut ok = 0;
        let mut energy = None;
        for seed in 1..=a.seeds {
            let s = ReplanSettings {
                seed,
                ..settings.clone()
            };
            let t0 = Instant::now();
            let r = replan(&robot, &library, q, entry, &s, true, &pool);
            let t = t0.elapsed().as_secs_f64();
            times.push(t);
            replan_s.push(t);
            if let Ok(p) = &r {
                ok += 1;
                replan_ok += 1;
                energy.get_or_insert(p.trajectory.energy_j);
            }
        }
        if let Some(dir) = &a.save {
            let s = ReplanSettings {
                seed: 1,
                ..settings.clone()
            };
            if let Ok(p) = replan(&robot, &library, q, entry, &s, false, &pool) {
                std::fs::create_dir_all(dir)?;
                let file = p.name.trim_start_matches("planned:").to_string() + ".traj.json";
                p.trajectory.save(&dir.join(file))?;
            }
        }
        let cold = if a.no_cold {
            None
        } else {
            let task = q.task(entries[entry].takeoff);
            let t0 = Instant::now();
            let planned = pool.install(|| plan::plan(&robot, &task, &planner_de_settings(1)))?;
            let t = t0.elapsed().as_secs_f64();
            cold_s.push(t);
            let feasible = planned.result.best_eval.is_feasible();
            cold_ok += usize::from(feasible);
            if feasible {
                if let Some(e) = energy {
                    energy_ratio.push(e / planned.result.best_eval.energy_j);
                }
            }
            Some((t, feasible))
        };
        rows.push(serde_json::json!({
            "motion": q.motion.name(), "dx_m": q.dx_m, "dy_m": q.dy_m, "dz_m": q.dz_m,
            "rotation_deg": q.rotation_deg, "nearest": entries[entry].name,
            "distance": distance, "replan_s": times, "replans_ok": ok,
            "replan_energy_j": energy,
            "cold_s": cold.map(|c| c.0), "cold_feasible": cold.map(|c| c.1),
        }));
        if !a.json {
            println!(
                "{} dx {:.3} dy {:.3} rot {:.1}: nearest {} at {distance:.2}; replans {ok}/{} ok, {:.1} ms median; cold {}",
                q.motion,
                q.dx_m,
                q.dy_m,
                q.rotation_deg,
                entries[entry].name,
                a.seeds,
                1e3 * percentile(&{
                    let mut t = times.clone();
                    t.sort_by(f64::total_cmp);
                    t
                }, 50.0),
                cold.map_or("-".into(), |(t, f)| format!(
                    "{:.0} ms, {}",
                    1e3 * t,
                    if f { "feasible" } else { "infeasible" }
                )),
            );
        }
    }
    replan_s.sort_by(f64::total_cmp);
    cold_s.sort_by(f64::total_cmp);
    energy_ratio.sort_by(f64::total_cmp);
    let summary = serde_json::json!({
        "library": a.library, "robot": library.index.robot, "requests": requests.len(),
        "threads": settings.threads, "population": settings.population,
        "generations": settings.max_generations, "spread": settings.spread,
        "replans": replan_s.len(), "replans_ok": replan_ok,
        "replan_p50_ms": 1e3 * percentile(&replan_s, 50.0),
        "replan_p99_ms": 1e3 * percentile(&replan_s, 99.0),
        "replan_max_ms": 1e3 * replan_s.last().copied().unwrap_or(f64::NAN),
        "cold_plans": cold_s.len(), "cold_feasible": cold_ok,
        "cold_p50_ms": 1e3 * percentile(&cold_s, 50.0),
        "cold_p99_ms": 1e3 * percentile(&cold_s, 99.0),
        "energy_ratio_p50": percentile(&energy_ratio, 50.0),
        "energy_ratio_max": energy_ratio.last().copied().unwrap_or(f64::NAN),
        "rows": rows,
    });
    if a.json {
        println!("{summary}");
    } else {
        println!(
            "{} requests between entries, {} threads: replan {}/{} ok, p50 {:.1} ms, p99 {:.1} ms; cold plan {}/{} feasible, p50 {:.0} ms, p99 {:.0} ms; replan energy / cold energy median {:.3}, max {:.3}",
            requests.len(),
            settings.threads,
            replan_ok,
            replan_s.len(),
            summary["replan_p50_ms"].as_f64().unwrap_or(f64::NAN),
            summary["replan_p99_ms"].as_f64().unwrap_or(f64::NAN),
            cold_ok,
            cold_s.len(),
            summary["cold_p50_ms"].as_f64().unwrap_or(f64::NAN),
            summary["cold_p99_ms"].as_f64().unwrap_or(f64::NAN),
            summary["energy_ratio_p50"].as_f64().unwrap_or(f64::NAN),
            summary["energy_ratio_max"].as_f64().unwrap_or(f64::NAN),
        );
    }
    Ok(())
}
