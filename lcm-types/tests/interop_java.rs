//! The lcm-spy jar (`scripts/lcm-spy-jar`: lcm-gen -j, javac, jar): its classes carry the same
//! fingerprints as the Rust types, and Java decodes and re-encodes Rust's bytes identically.
//! Needs a JDK; missing, the test is skipped, or fails under CHEETAH_REQUIRE_LCM=1 (scripts/test).

use std::io::Write as _;
use std::path::Path;
use std::process::Command;

use cheetah_lcm::wire::SampleRng;
use cheetah_lcm::*;

const JAVA: &str = r#"
import java.io.*;
import java.nio.file.*;
import lcm.lcm.LCMEncodable;

public class Interop {
    public static void main(String[] args) throws Exception {
        for (int i = 0; i < args.length; i += 2) {
            Class<?> c = Class.forName("lcmtypes." + args[i]);
            System.out.printf("%s %016x%n", args[i], c.getField("LCM_FINGERPRINT").getLong(null));
            DataInputStream in = new DataInputStream(new FileInputStream(args[i + 1]));
            ByteArrayOutputStream all = new ByteArrayOutputStream();
            while (in.available() > 0) {
                byte[] b = new byte[in.readInt()];
                in.readFully(b);
                LCMEncodable m = (LCMEncodable) c.getConstructor(byte[].class).newInstance((Object) b);
                ByteArrayOutputStream bo = new ByteArrayOutputStream();
                m.encode(new DataOutputStream(bo));
                DataOutputStream o = new DataOutputStream(all);
                o.writeInt(bo.size());
                o.write(bo.toByteArray());
            }
            Files.write(Paths.get(args[i + 1] + ".java"), all.toByteArray());
        }
    }
}
"#;

fn have(cmd: &str) -> bool {
    Command::new(cmd).arg("-version").output().is_ok()
}

#[test]
fn java_classes_from_the_spy_jar_agree_with_rust() {
    if !(have("javac") && have("jar") && Path::new("/usr/share/java/lcm.jar").exists()) {
        let msg = "java_classes_from_the_spy_jar_agree_with_rust: needs javac, jar and liblcm-java";
        if std::env::var("CHEETAH_REQUIRE_LCM").as_deref() == Ok("1") {
            panic!("{msg} (CHEETAH_REQUIRE_LCM=1)");
        }
        eprintln!("SKIPPED {msg}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let jar = dir.path().join("types.jar");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = Command::new(root.join("scripts/lcm-spy-jar"))
        .arg(&jar)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(dir.path().join("Interop.java"), JAVA).unwrap();
    let cp = format!(
        "/usr/share/java/lcm.jar:{}:{}",
        jar.display(),
        dir.path().display()
    );
    let st = Command::new("javac")
        .args(["-nowarn", "-cp", &cp, "-d"])
        .arg(dir.path())
        .arg(dir.path().join("Interop.java"))
        .status()
        .unwrap();
    assert!(st.success());

    let mut args = Vec::new();
    let mut sent: Vec<(&str, Vec<Vec<u8>>)> = Vec::new();
    macro_rules! write_samples {
        ($t:ty) => {{
            let mut rng = SampleRng::new(<$t>::FINGERPRINT);
            let msgs: Vec<Vec<u8>> = (0..20)
                .map(|_| {
                    <$t as wire::Sample>::sample(&mut rng)
                        .encode_to_vec()
                        .unwrap()
                })
                .collect();
            let p = dir.path().join(format!("{}.bin", <$t>::LCM_TYPE_NAME));
            let mut f = std::fs::File::create(&p).unwrap();
            for m in &msgs {
                f.write_all(&(m.len() as u32).to_be_bytes()).unwrap();
                f.write_all(m).unwrap();
            }
            args.push(<$t>::LCM_TYPE_NAME.to_string());
            args.push(p.display().to_string());
            sent.push((<$t>::LCM_TYPE_NAME, msgs));
        }};
    }
    for_each_lcm_type!(write_samples);
    let out = Command::new("java")
        .args(["-cp", &cp, "Interop"])
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let mut n = 0;
    for (line, t) in stdout.lines().zip(ALL_TYPES) {
        assert_eq!(line, format!("{} {:016x}", t.lcm_name, t.fingerprint));
        n += 1;
    }
    assert_eq!(n, ALL_TYPES.len());
    for (name, msgs) in &sent {
        let back = std::fs::read(dir.path().join(format!("{name}.bin.java"))).unwrap();
        let mut expect = Vec::new();
        for m in msgs {
            expect.extend_from_slice(&(m.len() as u32).to_be_bytes());
            expect.extend_from_slice(m);
        }
        assert!(back == expect, "{name}: Java re-encoding differs");
    }
}
