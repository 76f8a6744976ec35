//! Build script: generates the Rust message types from `lcm/*.lcm` (and the test-only types from
//! `tests/lcm/*.lcm`) with the crate's own codegen, and liblcm bindings with bindgen.

#[allow(dead_code)]
#[path = "codegen/mod.rs"]
mod codegen;

use std::path::{Path, PathBuf};

fn lcm_sources(dir: &Path) -> Vec<(String, String)> {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            println!("cargo:rerun-if-changed={}", p.display());
            let src = std::fs::read_to_string(&p)
                .unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()));
            let rel = p
                .strip_prefix(env!("CARGO_MANIFEST_DIR"))
                .unwrap_or(&p)
                .display()
                .to_string();
            (rel, src)
        })
        .collect()
}

fn generate(dir: &Path, out: &Path, registry: Option<&str>) {
    let files = lcm_sources(dir);
    let structs = codegen::parse_all(&files).unwrap_or_else(|e| panic!("{e}"));
    let code = codegen::emit_rust(
        &structs,
        &codegen::EmitOptions {
            runtime: "::cheetah_lcm",
            registry_macro: registry,
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(out, code).unwrap_or_else(|e| panic!("cannot write {}: {e}", out.display()));
}

fn main() {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    println!("cargo:rerun-if-changed=codegen/mod.rs");
    generate(
        &manifest.join("lcm"),
        &out_dir.join("lcm_types.rs"),
        Some("for_each_lcm_type"),
    );
    generate(
        &manifest.join("tests/lcm"),
        &out_dir.join("test_lcm_types.rs"),
        None,
    );

    // liblcm: link directly (pkg-config's lcm.pc also demands glib's development files).
    let header = Path::new("/usr/include/lcm/lcm.h");
    if !header.exists() {
        panic!(
            "{} not found: install Debian's liblcm-dev (apt-get install liblcm-dev libclang-dev)",
            header.display()
        );
    }
    println!("cargo:rerun-if-changed={}", header.display());
    println!("cargo:rustc-link-lib=lcm");
    let bindings = bindgen::Builder::default()
        .header_contents("wrapper.h", "#include <lcm/lcm.h>\n")
        .allowlist_function("lcm_.*")
        .allowlist_type("lcm_.*")
        .allowlist_var("LCM_.*")
        .layout_tests(false)
        .generate()
        .unwrap_or_else(|e| {
            panic!("bindgen on <lcm/lcm.h> failed (is libclang-dev installed?): {e}")
        });
    bindings
        .write_to_file(out_dir.join("lcm_sys.rs"))
        .expect("write lcm_sys.rs");
}
