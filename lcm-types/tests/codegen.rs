//! The `.lcm` parser and name mapping: what it accepts, and the errors (with file and line) for
//! what lcm-gen would reject.

use cheetah_lcm::codegen::{self, Dim};

fn parse(src: &str) -> Result<Vec<codegen::Struct>, codegen::ParseError> {
    codegen::parse_all(&[("x.lcm".into(), src.into())])
}

fn err(src: &str) -> String {
    parse(src).unwrap_err().to_string()
}

#[test]
fn parses_members_dims_consts_comments_and_packages() {
    let s = parse(
        "package a.b;\n/* block\n * doc */\nstruct t { // trailing\n  const int8_t K = -3, L = 0x7f;\n  const double D = 1e-3;\n  int32_t n, m; // the counts\n  float x[n][3], y[2];\n  string s;\n}\nstruct u { t inner; a.b.t qualified[2]; }",
    )
    .unwrap();
    assert_eq!(s.len(), 2);
    assert_eq!(s[0].package.as_deref(), Some("a.b"));
    assert_eq!(s[0].doc, "block\ndoc");
    assert_eq!(s[0].consts.len(), 3);
    assert_eq!(s[0].consts[1].value_text, "0x7f");
    let names: Vec<&str> = s[0].members.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["n", "m", "x", "y", "s"]);
    assert_eq!(
        s[0].members[2].dims,
        vec![
            Dim::Variable { member: "n".into() },
            Dim::Fixed {
                text: "3".into(),
                len: 3
            }
        ]
    );
    assert_eq!(s[0].member_docs["m"], "the counts");
    assert_eq!(s[1].members[1].type_name, "t");
    // Nested members add the nested fingerprint: u's differs from its base hash rotated.
    let fu = codegen::fingerprint(&s, "u").unwrap();
    assert_ne!(fu, codegen::base_hash(&s[1]).rotate_left(1));
}

#[test]
fn rejects_what_lcm_gen_rejects_with_file_and_line() {
    let e = err("struct t {\n  int32_t x;\n  nosuch_t y;\n}");
    assert!(
        e.starts_with("x.lcm:3:") && e.contains("unknown type nosuch_t"),
        "{e}"
    );
    assert!(err("struct t { float a[n]; int32_t n; }").contains("must be declared before"));
    assert!(err("struct t { float n; float a[n]; }").contains("scalar integer"));
    assert!(err("struct t { int32_t a; int32_t a; }").contains("declared twice"));
    assert!(err("struct t { const int8_t K = 300; }").contains("out of range"));
    assert!(err("struct t { const string K = 1; }").contains("numeric"));
    assert!(err("struct t { int32_t a[0]; }").contains("bad array size"));
    assert!(err("struct t { int32_t a }").contains("expected"));
    assert!(err("struct t { int32_t a; } struct t { }").contains("defined twice"));
    assert!(err("/* open").contains("unterminated"));
    assert!(err("struct t { int32_t fooBar; int32_t foo_bar; }").contains("snake_case"));
    assert!(err("struct t { int32_t a; ").contains("end of file"));
}

#[test]
fn rust_names() {
    assert_eq!(
        codegen::camel_case("leg_control_command_lcmt"),
        "LegControlCommandLcmt"
    );
    assert_eq!(codegen::camel_case("point2d_list_t"), "Point2dListT");
    assert_eq!(codegen::snake_case("vWorld"), "v_world");
    assert_eq!(codegen::snake_case("omegaBody"), "omega_body");
    assert_eq!(codegen::snake_case("R"), "r");
    assert_eq!(codegen::snake_case("tau_ff"), "tau_ff");
    assert_eq!(codegen::snake_case("leftStickAnalog"), "left_stick_analog");
    assert_eq!(codegen::snake_case("HTTPServer"), "http_server");
}

#[test]
fn keyword_members_become_raw_identifiers() {
    assert!(err("struct k { int32_t self; double self_; }").contains("collides"));
    let s = parse("struct k { int32_t type; double self; }").unwrap();
    let code = codegen::emit_rust(
        &s,
        &codegen::EmitOptions {
            runtime: "::cheetah_lcm",
            registry_macro: None,
        },
    )
    .unwrap();
    assert!(code.contains("pub r#type: i32,"), "{code}");
    assert!(code.contains("pub self_: f64,"), "{code}");
}
