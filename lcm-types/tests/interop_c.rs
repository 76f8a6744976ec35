//! Interoperation with C code that `lcm-gen -c` generates from the same `.lcm` files, compiled
//! here with `cc`: fingerprints agree (nested types included), C decodes and re-encodes what Rust
//! encodes byte for byte, Rust decodes what C encodes, and a message built field by field in C
//! decodes in Rust to the same values.

mod common;

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use cheetah_lcm::wire::SampleRng;
use cheetah_lcm::*;

struct CProg {
    _dir: tempfile::TempDir,
    exe: PathBuf,
    work: PathBuf,
}

fn c_name<T: LcmMessage>() -> String {
    // Test-only types live in package cheetah_test (lcm-gen's C prefixes the package).
    if ALL_TYPES.iter().any(|t| t.lcm_name == T::LCM_TYPE_NAME) {
        T::LCM_TYPE_NAME.to_string()
    } else {
        format!("cheetah_test_{}", T::LCM_TYPE_NAME)
    }
}

fn lcm_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    v.sort();
    v
}

fn build(names: &[String]) -> CProg {
    let dir = tempfile::tempdir().unwrap();
    let gen = dir.path().join("gen");
    std::fs::create_dir(&gen).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = lcm_files(&root.join("lcm"));
    files.extend(lcm_files(&root.join("tests/lcm")));
    let st = Command::new("lcm-gen")
        .args(["-c", "--c-cpath"])
        .arg(&gen)
        .arg("--c-hpath")
        .arg(&gen)
        .args(&files)
        .status()
        .expect("lcm-gen (Debian package liblcm-bin)");
    assert!(st.success());
    let mut c = String::from(
        "#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n#include <stdint.h>\n",
    );
    for n in names {
        c += &format!("#include \"{n}.h\"\n");
    }
    c += r#"
static unsigned char *slurp(const char *path, long *len) {
    FILE *f = fopen(path, "rb"); if (!f) { perror(path); exit(2); }
    fseek(f, 0, SEEK_END); *len = ftell(f); fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc(*len + 1); if (fread(b, 1, *len, f) != (size_t)*len) exit(2);
    fclose(f); return b;
}
static uint32_t be32(const unsigned char *p) { return ((uint32_t)p[0]<<24)|((uint32_t)p[1]<<16)|((uint32_t)p[2]<<8)|p[3]; }
static void put32(FILE *f, uint32_t v) { unsigned char b[4] = {v>>24, v>>16, v>>8, v}; fwrite(b, 1, 4, f); }
#define ROUNDTRIP(T) if (!strcmp(type, #T)) { \
    long len; unsigned char *in = slurp(argv[3], &len); FILE *out = fopen(argv[4], "wb"); long pos = 0; \
    while (pos + 4 <= len) { uint32_t n = be32(in + pos); pos += 4; T msg; \
        int used = T##_decode(in + pos, 0, (int)n, &msg); \
        if (used != (int)n) { fprintf(stderr, #T ": C decode returned %d for %u bytes\n", used, n); return 1; } \
        int sz = T##_encoded_size(&msg); unsigned char *o = malloc(sz); \
        if (T##_encode(o, 0, sz, &msg) != sz) { fprintf(stderr, #T ": C encode failed\n"); return 1; } \
        put32(out, (uint32_t)sz); fwrite(o, 1, sz, out); free(o); T##_decode_cleanup(&msg); pos += n; } \
    fclose(out); return 0; }
#define FINGERPRINT(T) printf("%s %016llx\n", #T, (unsigned long long)__##T##_get_hash());
static void write_one(const char *path, const void *buf, int n) { FILE *f = fopen(path, "wb"); fwrite(buf, 1, n, f); fclose(f); }
int main(int argc, char **argv) {
    if (argc < 2) return 2;
    if (!strcmp(argv[1], "fingerprints")) {
"#;
    for n in names {
        c += &format!("        FINGERPRINT({n})\n");
    }
    c += "        return 0;\n    }\n    if (!strcmp(argv[1], \"roundtrip\") && argc == 5) {\n        const char *type = argv[2];\n";
    for n in names {
        c += &format!("        ROUNDTRIP({n})\n");
    }
    c += r#"        fprintf(stderr, "unknown type %s\n", type); return 2;
    }
    if (!strcmp(argv[1], "make") && argc == 3) {
        char path[4096];
        leg_control_command_lcmt cmd; float *f = (float *)&cmd;
        for (int k = 0; k < 10; k++) for (int i = 0; i < 12; i++) f[k * 12 + i] = k * 100 + i;
        unsigned char buf[1024]; int n = leg_control_command_lcmt_encode(buf, 0, sizeof buf, &cmd);
        snprintf(path, sizeof path, "%s/cmd.bin", argv[2]); write_one(path, buf, n);
        jump_request_lcmt r; memset(&r, 0, sizeof r);
        float xs[2] = {0.3f, 0.6f}, ys[2] = {0.0f, -0.1f}, ls[2] = {0.05f, 0.1f}, ws[2] = {1.0f, 2.0f}, hs[2] = {0.1f, 0.15f};
        r.utime = 1234567; r.request_number = 7; r.motion = JUMP_REQUEST_LCMT_MOTION_FRONT_JUMP;
        r.target_dx_m = 0.8f; r.target_dz_m = 0.1f; r.target_yaw_rad = 0.5f;
        r.num_obstacles = 2; r.obstacle_x_m = xs; r.obstacle_y_m = ys; r.obstacle_length_m = ls; r.obstacle_width_m = ws; r.obstacle_height_m = hs;
        n = jump_request_lcmt_encode(buf, 0, sizeof buf, &r);
        snprintf(path, sizeof path, "%s/req.bin", argv[2]); write_one(path, buf, n);
        jump_status_lcmt s; memset(&s, 0, sizeof s);
        s.utime = 99; s.request_number = 7; s.state = JUMP_STATUS_LCMT_STATE_FLIGHT; s.progress = 0.5f;
        s.trajectory_name = "front_0.80m"; s.fault_code = JUMP_STATUS_LCMT_FAULT_NONE; s.reason = "in the air";
        n = jump_status_lcmt_encode(buf, 0, sizeof buf, &s);
        snprintf(path, sizeof path, "%s/status.bin", argv[2]); write_one(path, buf, n);
        return 0;
    }
    return 2;
}
"#;
    let main_c = dir.path().join("main.c");
    std::fs::write(&main_c, c).unwrap();
    let exe = dir.path().join("interop");
    let mut cc = Command::new("cc");
    cc.arg("-O1")
        .arg("-I")
        .arg(&gen)
        .arg("-o")
        .arg(&exe)
        .arg(&main_c);
    for e in std::fs::read_dir(&gen).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "c") {
            cc.arg(p);
        }
    }
    cc.arg("-llcm");
    let out = cc.output().expect("cc (Debian package gcc or clang)");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    CProg {
        _dir: dir,
        exe,
        work,
    }
}

macro_rules! name_of {
    ($t:ty) => {
        NAMES.with(|n| n.borrow_mut().push(c_name::<$t>()));
    };
}

thread_local! {
    static NAMES: std::cell::RefCell<Vec<String>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn prog() -> CProg {
    for_each_type_with_tests!(name_of);
    let names = NAMES.with(|n| n.borrow().clone());
    build(&names)
}

fn roundtrip_through_c<T: LcmMessage>(p: &CProg) -> usize {
    let mut rng = SampleRng::new(T::FINGERPRINT ^ 0x5eed);
    let msgs: Vec<T> = (0..40).map(|_| T::sample(&mut rng)).collect();
    let input = p.work.join(format!("{}.in", T::LCM_TYPE_NAME));
    let output = p.work.join(format!("{}.out", T::LCM_TYPE_NAME));
    let mut f = std::fs::File::create(&input).unwrap();
    let encoded: Vec<Vec<u8>> = msgs.iter().map(|m| m.encode_to_vec().unwrap()).collect();
    for e in &encoded {
        f.write_all(&(e.len() as u32).to_be_bytes()).unwrap();
        f.write_all(e).unwrap();
    }
    drop(f);
    let out = Command::new(&p.exe)
        .arg("roundtrip")
        .arg(c_name::<T>())
        .arg(&input)
        .arg(&output)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}: {}",
        T::LCM_TYPE_NAME,
        String::from_utf8_lossy(&out.stderr)
    );
    let back = std::fs::read(&output).unwrap();
    let mut pos = 0;
    for (m, e) in msgs.iter().zip(&encoded) {
        let n = u32::from_be_bytes(back[pos..pos + 4].try_into().unwrap()) as usize;
        let c_bytes = &back[pos + 4..pos + 4 + n];
        assert_eq!(
            c_bytes,
            &e[..],
            "{}: C re-encoding differs",
            T::LCM_TYPE_NAME
        );
        assert_eq!(&T::decode(c_bytes).unwrap(), m, "{}", T::LCM_TYPE_NAME);
        pos += 4 + n;
    }
    assert_eq!(pos, back.len());
    msgs.len()
}

#[test]
fn c_from_lcm_gen_agrees_with_rust() {
    let p = prog();

    // Fingerprints, including the recursive sums of nested types.
    let out = Command::new(&p.exe).arg("fingerprints").output().unwrap();
    assert!(out.status.success());
    let c_fps: BTreeMap<String, u64> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (n, h) = l.split_once(' ').unwrap();
            (n.to_string(), u64::from_str_radix(h, 16).unwrap())
        })
        .collect();
    macro_rules! fp_check {
        ($t:ty) => {
            assert_eq!(
                c_fps.get(&c_name::<$t>()),
                Some(&<$t>::FINGERPRINT),
                "{}",
                stringify!($t)
            );
        };
    }
    for_each_type_with_tests!(fp_check);
    assert_eq!(c_fps.len(), ALL_TYPES.len() + 6);

    // Rust -> C -> Rust for every type.
    let mut total = 0;
    macro_rules! rt {
        ($t:ty) => {
            total += roundtrip_through_c::<$t>(&p);
        };
    }
    for_each_type_with_tests!(rt);
    assert_eq!(total, 40 * (ALL_TYPES.len() + 6));

    // Messages built in C, decoded in Rust.
    let st = Command::new(&p.exe)
        .arg("make")
        .arg(&p.work)
        .status()
        .unwrap();
    assert!(st.success());
    let cmd =
        LegControlCommandLcmt::decode(&std::fs::read(p.work.join("cmd.bin")).unwrap()).unwrap();
    assert_eq!(
        (cmd.tau_ff[0], cmd.q_des[4], cmd.kd_joint[11]),
        (0.0, 204.0, 911.0)
    );
    let req = JumpRequestLcmt::decode(&std::fs::read(p.work.join("req.bin")).unwrap()).unwrap();
    assert_eq!(req.motion, JumpRequestLcmt::MOTION_FRONT_JUMP);
    assert_eq!((req.utime, req.request_number), (1234567, 7));
    assert_eq!(
        (req.target_dx_m, req.target_dz_m, req.target_yaw_rad),
        (0.8, 0.1, 0.5)
    );
    assert_eq!(req.obstacle_x_m, vec![0.3, 0.6]);
    assert_eq!(req.obstacle_height_m, vec![0.1, 0.15]);
    let st = JumpStatusLcmt::decode(&std::fs::read(p.work.join("status.bin")).unwrap()).unwrap();
    assert_eq!(st.state, JumpStatusLcmt::STATE_FLIGHT);
    assert_eq!(st.trajectory_name, "front_0.80m");
    assert_eq!(st.reason, "in the air");
    assert_eq!(st.progress, 0.5);
}
