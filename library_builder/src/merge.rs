//! `jump-library merge`: the shards of a library built with `build --shard K/N` (one directory
//! each, e.g. one per Slurm array task) joined into one library directory. Every shard must come
//! from the same spec (its hash), the same robot (its description's hash) and the same builder
//! version, be finished (`pending: 0`) and hold all of its slice; shards 1..N must all be there
//! once. Each entry's trajectory is read and checked against its shard's index (checksum, task)
//! before it is copied; the task records are copied too, so the merged library resumes like an
//! unsharded one. The merged index is the one an unsharded build writes (entries by energy, the
//! failure lists by name). Every file is written atomically.
use crate::build::{record_file, with_outcomes, Outcome};
use anyhow::{bail, Context};
use cheetah_jump::library::index::INDEX_FILE;
use cheetah_jump::library::{Index, Library};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What `merge` wrote.
pub struct MergeReport {
    pub index: Index,
    pub index_path: PathBuf,
    pub shards: usize,
}

fn check_same(
    field: &str,
    first: &str,
    first_dir: &Path,
    this: &str,
    dir: &Path,
) -> anyhow::Result<()> {
    if first != this {
        bail!(
            "{}: {field} `{this}` differs from {}'s `{first}`: shards of another {} cannot be merged",
            dir.join(INDEX_FILE).display(),
            first_dir.join(INDEX_FILE).display(),
            match field {
                "spec_hash" => "spec",
                "robot_hash" | "robot" => "robot",
                _ => "builder version",
            }
        );
    }
    Ok(())
}

/// Merges the libraries in `shards` into `out` (which must not be one of them).
pub fn merge(shards: &[PathBuf], out: &Path) -> anyhow::Result<MergeReport> {
    if shards.is_empty() {
        bail!("give the shard directories to merge");
    }
    let libs = shards
        .iter()
        .map(|d| Library::load(d).with_context(|| format!("shard {}", d.display())))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let out_canon = std::fs::canonicalize(out).ok();
    let first = &libs[0];
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    for lib in &libs {
        let path = lib.dir.join(INDEX_FILE);
        let i = &lib.index;
        if out_canon.is_some() && std::fs::canonicalize(&lib.dir).ok() == out_canon {
            bail!(
                "--out {} is one of the shards: merge into a new directory",
                out.display()
            );
        }
        if i.builder_version.is_empty() || i.robot_hash.is_empty() {
            bail!(
                "{}: no `builder_version` or `robot_hash`: built before shards recorded them; build it again",
                path.display()
            );
        }
        let Some(sh) = i.shard else {
            bail!(
                "{}: not a shard (no `shard` field): built without --shard",
                path.display()
            );
        };
        check_same(
            "spec_hash",
            &first.index.spec_hash,
            &first.dir,
            &i.spec_hash,
            &lib.dir,
        )?;
        check_same(
            "robot_hash",
            &first.index.robot_hash,
            &first.dir,
            &i.robot_hash,
            &lib.dir,
        )?;
        check_same("robot", &first.index.robot, &first.dir, &i.robot, &lib.dir)?;
        check_same(
            "builder_version",
            &first.index.builder_version,
            &first.dir,
            &i.builder_version,
            &lib.dir,
        )?;
        let n = first.index.shard.map_or(0, |s| s.n);
        if sh.n != n {
            bail!(
                "{}: shard {}/{} of a build in {} shards, {} is of {n}",
                path.display(),
                sh.k,
                sh.n,
                sh.n,
                first.dir.display()
            );
        }
        if let Some(other) = seen.insert(sh.k, &lib.dir) {
            bail!(
                "shard {}/{} given twice: {} and {}",
                sh.k,
                sh.n,
                other.display(),
                lib.dir.display()
            );
        }
        if i.pending != 0 {
            bail!(
                "{}: {} tasks pending: the shard's build did not finish (run it again to resume)",
                path.display(),
                i.pending
            );
        }
        let held = i.entries.len() + i.failed.len() + i.not_landed.len();
        if held != sh.tasks {
            bail!(
                "{}: holds {held} tasks, its shard has {}",
                path.display(),
                sh.tasks
            );
        }
    }
    let n = first.index.shard.map_or(0, |s| s.n);
    let missing: Vec<String> = (1..=n)
        .filter(|k| !seen.contains_key(k))
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        bail!("shard(s) {} missing", missing.join(", "));
    }
    let traj_dir = out.join(cheetah_jump::library::index::TRAJECTORY_DIR);
    let task_dir = out.join(crate::build::TASK_DIR);
    for d in [&traj_dir, &task_dir] {
        std::fs::create_dir_all(d).with_context(|| format!("{}", d.display()))?;
    }
    let copy = |from: &Path, to: &Path| -> anyhow::Result<()> {
        let bytes = std::fs::read(from).with_context(|| format!("{}", from.display()))?;
        cheetah_jump::yaml::write_atomic(to, &bytes).with_context(|| format!("{}", to.display()))
    };
    let mut outcomes = Vec::new();
    let mut names: BTreeMap<String, &Path> = BTreeMap::new();
    for lib in &libs {
        let i = &lib.index;
        let all = i
            .entries
            .iter()
            .map(|e| Outcome::Landed(e.clone()))
            .chain(i.not_landed.iter().map(|n| Outcome::NotLanded(n.clone())))
            .chain(i.failed.iter().map(|f| Outcome::Failed(f.clone())));
        for o in all {
            if let Some(other) = names.insert(o.name().to_string(), &lib.dir) {
                bail!(
                    "task `{}` is in two shards: {} and {}",
                    o.name(),
                    other.display(),
                    lib.dir.display()
                );
            }
            if let Outcome::Landed(e) = &o {
                // Checked against the shard's index (checksum, task, energy, design) first.
                lib.trajectory(e)
                    .with_context(|| format!("shard {}", lib.dir.display()))?;
                copy(&lib.file_path(e), &out.join(&e.file))?;
            }
            let record = lib.dir.join(record_file(o.name()));
            if record.is_file() {
                copy(&record, &out.join(record_file(o.name())))?;
            }
            outcomes.push(o);
        }
    }
    let header = Index {
        shard: None,
        pending: 0,
        ..first.index.clone()
    };
    let index = with_outcomes(header, outcomes);
    let index_path = out.join(INDEX_FILE);
    cheetah_jump::yaml::save(&index, &index_path)?;
    Ok(MergeReport {
        index,
        index_path,
        shards: libs.len(),
    })
}
