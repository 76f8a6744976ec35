//! Fingerprints: the reference vectors computed by the crate's codegen, the generated constants,
//! and lcm-gen's own output on this repository's `.lcm` files.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use cheetah_lcm::codegen;
use cheetah_lcm::*;

fn fp_of(src: &str, name: &str) -> u64 {
    let structs = codegen::parse_all(&[("test.lcm".into(), src.into())]).expect("parse");
    codegen::fingerprint(&structs, name).expect("known struct")
}

#[test]
fn reference_vectors_from_lcm_wire_md() {
    assert_eq!(
        fp_of(
            "struct temperature_t { int64_t utime; double degCelsius; }",
            "temperature_t"
        ),
        0xa07fa3d64cbea6ea
    );
    assert_eq!(
        fp_of(
            "struct point2d_list_t { int32_t npoints; double points[npoints][2]; }",
            "point2d_list_t"
        ),
        0x4f85d1e7da2fc594
    );
    assert_eq!(fp_of("struct empty_t { }", "empty_t"), 0x000000002468acf0);
}

#[test]
fn generated_constants_equal_the_upstream_fingerprints() {
    // cheetah-interface.md and issue 2.
    assert_eq!(LegControlCommandLcmt::FINGERPRINT, 0x277f792b531376cf);
    assert_eq!(LegControlDataLcmt::FINGERPRINT, 0x4fa4eeb480fbd94f);
    assert_eq!(StateEstimatorLcmt::FINGERPRINT, 0x86530874c8755cb7);
    assert_eq!(GamepadLcmt::FINGERPRINT, 0x6f8e39912af60b9e);
    assert_eq!(ControlParameterRequestLcmt::FINGERPRINT, 0xd04fd3eca4a52d73);
    assert_eq!(
        ControlParameterResponesLcmt::FINGERPRINT,
        0xd04fd3eca4a52d73
    );
    // The trait constant is the inherent one.
    assert_eq!(
        <LegControlCommandLcmt as LcmMessage>::FINGERPRINT,
        LegControlCommandLcmt::FINGERPRINT
    );
}

#[test]
fn encoded_sizes_match_the_reference() {
    assert_eq!(LegControlCommandLcmt::default().encoded_len(), 488);
    assert_eq!(LegControlDataLcmt::default().encoded_len(), 248);
    assert_eq!(StateEstimatorLcmt::default().encoded_len(), 96);
    assert_eq!(GamepadLcmt::default().encoded_len(), 80);
    assert_eq!(ControlParameterRequestLcmt::default().encoded_len(), 146);
    // docs/lcm.md
    assert_eq!(SimulatorLcmt::default().encoded_len(), 872);
    assert_eq!(JumpRequestLcmt::default().encoded_len(), 49);
    let two = JumpRequestLcmt {
        num_obstacles: 2,
        obstacle_x_m: vec![0.0; 2],
        obstacle_y_m: vec![0.0; 2],
        obstacle_length_m: vec![0.0; 2],
        obstacle_width_m: vec![0.0; 2],
        obstacle_height_m: vec![0.0; 2],
        ..Default::default()
    };
    assert_eq!(two.encoded_len(), 49 + 2 * 20);
    assert_eq!(SimulatorLcmt::FINGERPRINT, 0x938b89fe2704e97c);
}

#[test]
fn the_hash_uses_signed_chars_and_arithmetic_shift() {
    // A member name of 200 bytes hashes its length as the signed char -56, and bytes >= 0x80 are
    // negative: an unsigned implementation gives another value.
    let long = "a".repeat(200);
    let v = codegen::hash_string(0x12345678, &long);
    let mut unsigned: u64 = 0x12345678;
    unsigned = ((unsigned << 8) ^ (unsigned >> 55)).wrapping_add(200);
    for _ in 0..200 {
        unsigned = ((unsigned << 8) ^ (unsigned >> 55)).wrapping_add(u64::from(b'a'));
    }
    assert_ne!(v as u64, unsigned);
    // Direct check of one step with a negative state and a negative char.
    assert_eq!(
        codegen::hash_update(-1, -1),
        ((-1i64 << 8) ^ -1).wrapping_add(-1)
    );
}

fn lcm_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .expect("lcm dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    v.sort();
    v
}

/// Runs `lcm-gen -c` on `files` and returns the base hash constant of each struct from the `.c`.
fn lcm_gen_base_hashes(files: &[std::path::PathBuf]) -> BTreeMap<String, u64> {
    let dir = tempfile::tempdir().expect("tempdir");
    let st = Command::new("lcm-gen")
        .arg("-c")
        .arg("--c-cpath")
        .arg(dir.path())
        .arg("--c-hpath")
        .arg(dir.path())
        .args(files)
        .status()
        .expect("lcm-gen must be installed (Debian package liblcm-bin)");
    assert!(st.success(), "lcm-gen -c failed");
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(dir.path()).expect("out dir") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|x| x == "c") {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            let text = std::fs::read_to_string(&p).expect("read .c");
            let marker = "uint64_t hash = (uint64_t)0x";
            let i = text.find(marker).expect("hash constant in lcm-gen output") + marker.len();
            let hex: String = text[i..]
                .chars()
                .take_while(|c| c.is_ascii_hexdigit())
                .collect();
            out.insert(name, u64::from_str_radix(&hex, 16).expect("hex"));
        }
    }
    out
}

fn check_against_lcm_gen(dir: &Path) -> usize {
    let files = lcm_files(dir);
    let sources: Vec<(String, String)> = files
        .iter()
        .map(|p| (p.display().to_string(), std::fs::read_to_string(p).unwrap()))
        .collect();
    let structs = codegen::parse_all(&sources).expect("parse");
    let theirs = lcm_gen_base_hashes(&files);
    assert_eq!(theirs.len(), structs.len(), "one .c per struct");
    for s in &structs {
        // lcm-gen -c names the file after `package_name`.
        let c_name = match &s.package {
            Some(p) => format!("{}_{}", p.replace('.', "_"), s.name),
            None => s.name.clone(),
        };
        assert_eq!(
            Some(&codegen::base_hash(s)),
            theirs.get(&c_name),
            "base hash of {}",
            s.name
        );
    }
    structs.len()
}

#[test]
fn base_hashes_equal_lcm_gen_on_the_repository_types() {
    let n = check_against_lcm_gen(&Path::new(env!("CARGO_MANIFEST_DIR")).join("lcm"));
    assert_eq!(n, ALL_TYPES.len());
    // These types have no nested members, so the fingerprint is rotl1(base hash) as in lcm-gen.
    let files = lcm_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("lcm"));
    let theirs = lcm_gen_base_hashes(&files);
    for t in ALL_TYPES {
        assert_eq!(
            t.fingerprint,
            theirs[t.lcm_name].rotate_left(1),
            "{}",
            t.lcm_name
        );
    }
}

#[test]
fn base_hashes_equal_lcm_gen_on_the_test_types() {
    let n = check_against_lcm_gen(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/lcm"));
    assert!(n >= 6);
}
