//! `jump-library plot`: for a planned front jump and the LCM log of its closed-loop run
//! (`verify --log`), every picture is written, decodes as a PNG, SVG or GIF of the size that
//! `plot --help` states, and the GIF has one frame per 1/fps of the run; a log without messages,
//! or without the simulator's ground truth, is refused with an error naming the file, and no
//! picture is written.
use cheetah_lcm::log::LogWriter;
use cheetah_lcm::JumpStatusLcmt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The sizes `plot --help` states, px.
const SIZES: [(&str, u32, u32); 7] = [
    ("com", 1000, 900),
    ("attitude", 1000, 800),
    ("joints", 1400, 1000),
    ("torques", 1400, 1000),
    ("forces", 1000, 800),
    ("history", 1000, 1000),
    ("robot", 1200, 480),
];

/// The demo's jump, planned through the CLI: trajectory and convergence history.
fn planned_front_jump(dir: &Path) -> (PathBuf, PathBuf) {
    let (traj, history) = (dir.join("front-jump.traj.json"), dir.join("history.csv"));
    ok(bin()
        .args([
            "plan",
            "--robot",
            "mini-cheetah",
            "--motion",
            "front-jump",
            "--dx",
            "0.3",
        ])
        .args(["--seed", "2", "--out"])
        .arg(&traj)
        .arg("--history")
        .arg(&history)
        .output()
        .unwrap());
    (traj, history)
}

/// Width and height from an SVG's root element.
fn svg_size(text: &str) -> (u32, u32) {
    let root = &text[text.find("<svg").expect("no <svg")..];
    let attr = |name: &str| -> u32 {
        let key = format!(" {name}=\"");
        let i = root.find(&key).unwrap_or_else(|| panic!("no {name}")) + key.len();
        root[i..root[i..].find('"').unwrap() + i].parse().unwrap()
    };
    (attr("width"), attr("height"))
}

#[test]
fn plot_writes_every_picture_at_its_stated_size() {
    let dir = tempfile::tempdir().unwrap();
    let (traj, history) = planned_front_jump(dir.path());
    let log = dir.path().join("run.lcmlog");
    ok(bin()
        .args(["verify", "--trajectory"])
        .arg(&traj)
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap());
    let help =
        String::from_utf8(ok(bin().args(["plot", "--help"]).output().unwrap()).stdout).unwrap();
    for (name, w, h) in SIZES {
        assert!(
            help.lines()
                .any(|l| l.trim_start().starts_with(name) && l.contains(&format!("({w} x {h} px"))),
            "--help does not state {name} at {w} x {h}:\n{help}"
        );
    }
    let out = dir.path().join("plots");
    let fps = 10.0;
    let o = ok(bin()
        .args(["plot", "--json", "--fps", &fps.to_string(), "--trajectory"])
        .arg(&traj)
        .arg("--log")
        .arg(&log)
        .arg("--history")
        .arg(&history)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap());
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let files = report["files"].as_array().unwrap();
    // Six figures as PNG and SVG, the GIF and its still frame.
    assert_eq!(files.len(), 6 * 2 + 2, "{report}");
    let samples = report["log_samples"].as_u64().unwrap();
    assert!(samples > 1000, "{report}");
    for f in files {
        let path = PathBuf::from(f["path"].as_str().unwrap());
        let stem = path.file_stem().unwrap().to_str().unwrap();
        let base = stem.strip_suffix("-frame").unwrap_or(stem);
        let (_, w, h) = *SIZES
            .iter()
            .find(|s| s.0 == base)
            .unwrap_or_else(|| panic!("unexpected file {}", path.display()));
        assert_eq!(
            (f["width_px"].as_u64(), f["height_px"].as_u64()),
            (Some(w.into()), Some(h.into()))
        );
        let bytes = std::fs::read(&path).unwrap();
        match f["format"].as_str().unwrap() {
            "png" => {
                let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert_eq!((img.width(), img.height()), (w, h), "{}", path.display());
                // Not a blank canvas: plotted pixels of more than two colours.
                let rgb = img.to_rgb8();
                let mut colours: Vec<[u8; 3]> = rgb.pixels().map(|p| p.0).collect();
                colours.sort_unstable();
                colours.dedup();
                assert!(
                    colours.len() > 16,
                    "{}: {} colours",
                    path.display(),
                    colours.len()
                );
            }
            "svg" => {
                let text = String::from_utf8(bytes).unwrap();
                assert_eq!(svg_size(&text), (w, h), "{}", path.display());
                assert!(text.trim_end().ends_with("</svg>"), "{}", path.display());
                assert!(text.contains("<polyline"), "{}: no curve", path.display());
            }
            "gif" => {
                use image::AnimationDecoder;
                let decoder = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(bytes))
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                let frames = decoder.into_frames().collect_frames().unwrap();
                assert_eq!(frames.len() as u64, f["frames"].as_u64().unwrap());
                for fr in &frames {
                    assert_eq!(fr.buffer().dimensions(), (w, h));
                }
                // One frame per 1/fps over the shown run: BEFORE_JUMP_S before the jump to
                // AFTER_PLAN_S after the plan's end (0.3 s and 0.7 s).
                let t = cheetah_jump::trajectory::Trajectory::load(&traj).unwrap();
                let expected = ((t.phase_times.end_s + 0.3 + 0.7) * fps).round() as usize;
                assert!(
                    frames.len().abs_diff(expected) <= 1,
                    "{} frames, expected {expected}",
                    frames.len()
                );
            }
            other => panic!("format {other}"),
        }
    }
    // The plan alone also animates (the plan's own poses).
    let plan_only = dir.path().join("plan-only");
    ok(bin()
        .args(["plot", "--fps", "5", "--trajectory"])
        .arg(&traj)
        .arg("--out")
        .arg(&plan_only)
        .output()
        .unwrap());
    assert!(plan_only.join("robot.gif").is_file());
    assert!(plan_only.join("joints.svg").is_file());
}

fn refused(log: &Path, out: &Path) -> String {
    let o = bin()
        .args(["plot", "--log"])
        .arg(log)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(!o.status.success(), "a useless log was plotted");
    assert!(
        !out.exists() || std::fs::read_dir(out).unwrap().next().is_none(),
        "pictures were written for a useless log"
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_log_without_messages_or_without_ground_truth_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.lcmlog");
    std::fs::write(&empty, b"").unwrap();
    let err = refused(&empty, &dir.path().join("out-empty"));
    assert!(
        err.contains(&empty.display().to_string()) && err.contains("no messages"),
        "{err}"
    );
    // Garbage without one sync word holds no message either.
    let garbage = dir.path().join("garbage.lcmlog");
    std::fs::write(&garbage, [0x55u8; 1000]).unwrap();
    let err = refused(&garbage, &dir.path().join("out-garbage"));
    assert!(
        err.contains("garbage.lcmlog") && err.contains("no messages"),
        "{err}"
    );

    let status_only = dir.path().join("status-only.lcmlog");
    let mut w = LogWriter::create(&status_only).unwrap();
    w.write_message(0, "jump_status", &JumpStatusLcmt::default())
        .unwrap();
    w.finish().unwrap();
    let err = refused(&status_only, &dir.path().join("out-status"));
    assert!(
        err.contains("status-only.lcmlog")
            && err.contains("simulator_state")
            && err.contains("jump_status"),
        "{err}"
    );
}
