//! The LCM type-language compiler used by `build.rs` (and by the tests, through `cheetah_lcm::codegen`):
//! it parses `.lcm` files, computes fingerprints exactly as `lcm-gen` 1.3.1 does, and emits Rust.
//!
//! It has no dependencies so the build script can `#[path]`-include it; the library includes the same
//! file so tests check the very code that generated the types.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::{self, Write as _};

/// The LCM primitive type names, as written in `.lcm` files.
pub const PRIMITIVES: [&str; 9] = [
    "int8_t", "int16_t", "int32_t", "int64_t", "byte", "float", "double", "string", "boolean",
];

const INTEGER_TYPES: [&str; 4] = ["int8_t", "int16_t", "int32_t", "int64_t"];

/// One array dimension of a member, with its size kept as written (the fingerprint hashes the text).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// `[12]`: the literal text and its value.
    Fixed { text: String, len: usize },
    /// `[n]`: the name of an earlier integer member holding the length.
    Variable { member: String },
}

impl Dim {
    /// lcm-gen's dimension mode: 0 constant, 1 variable.
    pub fn mode(&self) -> i8 {
        match self {
            Dim::Fixed { .. } => 0,
            Dim::Variable { .. } => 1,
        }
    }
    /// The size exactly as written in the source.
    pub fn size_text(&self) -> &str {
        match self {
            Dim::Fixed { text, .. } => text,
            Dim::Variable { member } => member,
        }
    }
}

/// A struct member.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    pub name: String,
    /// The type name as written, without any package qualifier.
    pub type_name: String,
    pub dims: Vec<Dim>,
    pub line: usize,
}

impl Member {
    pub fn is_primitive(&self) -> bool {
        PRIMITIVES.contains(&self.type_name.as_str())
    }
}

/// A `const` declaration inside a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Const {
    pub name: String,
    pub type_name: String,
    /// The value as written (validated to fit the type).
    pub value_text: String,
    /// A `///` doc text collected from the comments right above or on the declaration line.
    pub doc: String,
}

/// A parsed `struct`.
#[derive(Debug, Clone, PartialEq)]
pub struct Struct {
    pub name: String,
    pub package: Option<String>,
    pub members: Vec<Member>,
    pub consts: Vec<Const>,
    /// Comment text directly above the struct (becomes the Rust doc comment).
    pub doc: String,
    /// Comment text attached to each member by name.
    pub member_docs: HashMap<String, String>,
    pub file: String,
}

/// A parse or validation error naming the file and line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.message)
    }
}

impl std::error::Error for ParseError {}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Punct(char),
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    line: usize,
    /// Comments seen between the previous token and this one.
    comment_before: String,
}

/// Tokens, and the `// ...` comments that follow code on a line, by line number.
type Tokenized = (Vec<Token>, Vec<(usize, String)>);

fn tokenize(file: &str, src: &str) -> Result<Tokenized, ParseError> {
    let chars: Vec<char> = src.chars().collect();
    let mut toks = Vec::new();
    // Trailing comments: (line, text) for `// ...` after code on the same line.
    let mut line_comments = Vec::new();
    let mut pending = String::new();
    let mut line = 1;
    let mut i = 0;
    let mut last_tok_line = 0;
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && chars.get(i + 1) == Some(&'/') {
            let start = i + 2;
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            let text = text.trim().to_string();
            if last_tok_line == line {
                line_comments.push((line, text));
            } else {
                if !pending.is_empty() {
                    pending.push('\n');
                }
                pending.push_str(&text);
            }
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            let start_line = line;
            i += 2;
            let start = i;
            loop {
                if i + 1 >= chars.len() {
                    return Err(ParseError {
                        file: file.to_string(),
                        line: start_line,
                        message: "unterminated /* comment".into(),
                    });
                }
                if chars[i] == '*' && chars[i + 1] == '/' {
                    break;
                }
                if chars[i] == '\n' {
                    line += 1;
                }
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            i += 2;
            let cleaned: Vec<&str> = text
                .lines()
                .map(|l| l.trim().trim_start_matches('*').trim())
                .filter(|l| !l.is_empty())
                .collect();
            if !pending.is_empty() {
                pending.push('\n');
            }
            pending.push_str(&cleaned.join("\n"));
        } else if "{}[];,=".contains(c) {
            toks.push(Token {
                tok: Tok::Punct(c),
                line,
                comment_before: std::mem::take(&mut pending),
            });
            last_tok_line = line;
            i += 1;
        } else if c.is_ascii_alphanumeric() || c == '_' || c == '.' || c == '-' || c == '+' {
            let start = i;
            while i < chars.len() {
                let d = chars[i];
                let exp_sign = (d == '-' || d == '+')
                    && i > start
                    && matches!(chars[i - 1], 'e' | 'E')
                    && chars[start].is_ascii_digit()
                    || (d == '-' || d == '+') && i == start;
                if d.is_ascii_alphanumeric() || d == '_' || d == '.' || exp_sign {
                    i += 1;
                } else {
                    break;
                }
            }
            toks.push(Token {
                tok: Tok::Word(chars[start..i].iter().collect()),
                line,
                comment_before: std::mem::take(&mut pending),
            });
            last_tok_line = line;
        } else {
            return Err(ParseError {
                file: file.to_string(),
                line,
                message: format!("unexpected character {c:?}"),
            });
        }
    }
    Ok((toks, line_comments))
}

struct Parser<'a> {
    file: &'a str,
    toks: Vec<Token>,
    pos: usize,
}

impl Parser<'_> {
    fn err<T>(&self, message: impl Into<String>) -> Result<T, ParseError> {
        let line = self
            .toks
            .get(self.pos)
            .or_else(|| self.toks.last())
            .map_or(1, |t| t.line);
        Err(ParseError {
            file: self.file.to_string(),
            line,
            message: message.into(),
        })
    }
    fn peek(&self) -> Option<&Token> {
        self.toks.get(self.pos)
    }
    fn next_word(&mut self, what: &str) -> Result<(String, usize), ParseError> {
        match self.toks.get(self.pos) {
            Some(Token {
                tok: Tok::Word(w),
                line,
                ..
            }) => {
                let r = (w.clone(), *line);
                self.pos += 1;
                Ok(r)
            }
            Some(t) => {
                let t = format!("{:?}", t.tok);
                self.err(format!("expected {what}, found {t}"))
            }
            None => self.err(format!("expected {what}, found end of file")),
        }
    }
    fn expect(&mut self, c: char) -> Result<(), ParseError> {
        match self.toks.get(self.pos) {
            Some(Token {
                tok: Tok::Punct(p), ..
            }) if *p == c => {
                self.pos += 1;
                Ok(())
            }
            Some(t) => {
                let t = format!("{:?}", t.tok);
                self.err(format!("expected '{c}', found {t}"))
            }
            None => self.err(format!("expected '{c}', found end of file")),
        }
    }
    fn eat(&mut self, c: char) -> bool {
        if matches!(self.peek(), Some(Token { tok: Tok::Punct(p), .. }) if *p == c) {
            self.pos += 1;
            true
        } else {
            false
        }
    }
}

fn is_ident(s: &str) -> bool {
    let mut cs = s.chars();
    matches!(cs.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Parses one `.lcm` source text. `file` is used in error messages only.
pub fn parse_file(file: &str, src: &str) -> Result<Vec<Struct>, ParseError> {
    let (toks, line_comments) = tokenize(file, src)?;
    let trailing: HashMap<usize, String> = line_comments.into_iter().collect();
    let mut p = Parser { file, toks, pos: 0 };
    let mut package = None;
    let mut structs = Vec::new();
    while let Some(tok) = p.peek().cloned() {
        let (kw, _) = p.next_word("'struct' or 'package'")?;
        match kw.as_str() {
            "package" => {
                let (name, _) = p.next_word("package name")?;
                p.expect(';')?;
                package = Some(name);
            }
            "struct" => {
                let (name, _) = p.next_word("struct name")?;
                if !is_ident(&name) {
                    return p.err(format!("bad struct name {name:?}"));
                }
                p.expect('{')?;
                let mut s = Struct {
                    name,
                    package: package.clone(),
                    members: Vec::new(),
                    consts: Vec::new(),
                    doc: tok.comment_before.clone(),
                    member_docs: HashMap::new(),
                    file: file.to_string(),
                };
                while !p.eat('}') {
                    parse_decl(&mut p, &mut s, &trailing)?;
                }
                structs.push(s);
            }
            other => return p.err(format!("expected 'struct' or 'package', found {other:?}")),
        }
    }
    Ok(structs)
}

fn parse_decl(
    p: &mut Parser<'_>,
    s: &mut Struct,
    trailing: &HashMap<usize, String>,
) -> Result<(), ParseError> {
    let doc_before = p
        .peek()
        .map(|t| t.comment_before.clone())
        .unwrap_or_default();
    let (first, line) = p.next_word("a type or 'const'")?;
    let with_trailing = |doc: &str, line: usize| -> String {
        match trailing.get(&line) {
            Some(t) if doc.is_empty() => t.clone(),
            Some(t) => format!("{doc}\n{t}"),
            None => doc.to_string(),
        }
    };
    if first == "const" {
        let (ty, _) = p.next_word("constant type")?;
        if !PRIMITIVES.contains(&ty.as_str()) || ty == "string" || ty == "boolean" {
            return p.err(format!("constant type must be numeric, found {ty:?}"));
        }
        loop {
            let (name, nline) = p.next_word("constant name")?;
            if !is_ident(&name) {
                return p.err(format!("bad constant name {name:?}"));
            }
            p.expect('=')?;
            let (value, _) = p.next_word("constant value")?;
            if let Err(m) = check_const_value(&ty, &value) {
                return p.err(format!("constant {name}: {m}"));
            }
            s.consts.push(Const {
                name,
                type_name: ty.clone(),
                value_text: value,
                doc: with_trailing(&doc_before, nline),
            });
            if p.eat(';') {
                break;
            }
            p.expect(',')?;
        }
        return Ok(());
    }
    let type_name = first.rsplit('.').next().unwrap_or(&first).to_string();
    if !is_ident(&type_name) {
        return p.err(format!("bad type name {first:?}"));
    }
    loop {
        let (name, mline) = p.next_word("member name")?;
        if !is_ident(&name) {
            return p.err(format!("bad member name {name:?}"));
        }
        let mut dims = Vec::new();
        while p.eat('[') {
            let (size, _) = p.next_word("array size")?;
            p.expect(']')?;
            if size.chars().all(|c| c.is_ascii_digit()) {
                match size.parse::<usize>() {
                    Ok(len) if len > 0 => dims.push(Dim::Fixed { text: size, len }),
                    _ => return p.err(format!("member {name}: bad array size {size:?}")),
                }
            } else if is_ident(&size) {
                dims.push(Dim::Variable { member: size });
            } else {
                return p.err(format!("member {name}: bad array size {size:?}"));
            }
        }
        let doc = with_trailing(&doc_before, mline);
        if !doc.is_empty() {
            s.member_docs.insert(name.clone(), doc);
        }
        s.members.push(Member {
            name,
            type_name: type_name.clone(),
            dims,
            line,
        });
        if p.eat(';') {
            break;
        }
        p.expect(',')?;
    }
    Ok(())
}

fn check_const_value(ty: &str, v: &str) -> Result<(), String> {
    let int = |lo: i128, hi: i128| -> Result<(), String> {
        let (neg, body) = match v.strip_prefix('-') {
            Some(b) => (true, b),
            None => (false, v.strip_prefix('+').unwrap_or(v)),
        };
        let parsed = if let Some(h) = body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
            i128::from_str_radix(h, 16)
        } else {
            body.parse::<i128>()
        };
        match parsed {
            Ok(x) => {
                let x = if neg { -x } else { x };
                if x < lo || x > hi {
                    Err(format!("value {v} out of range for {ty}"))
                } else {
                    Ok(())
                }
            }
            Err(_) => Err(format!("bad integer {v:?}")),
        }
    };
    match ty {
        "int8_t" => int(i8::MIN.into(), i8::MAX.into()),
        "byte" => int(0, 255),
        "int16_t" => int(i16::MIN.into(), i16::MAX.into()),
        "int32_t" => int(i32::MIN.into(), i32::MAX.into()),
        "int64_t" => int(i64::MIN.into(), i64::MAX.into()),
        "float" | "double" => match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(()),
            _ => Err(format!("bad floating-point value {v:?}")),
        },
        _ => Err(format!("type {ty} cannot be a constant")),
    }
}

/// Checks a set of structs for the rules lcm-gen enforces plus what the Rust emitter needs.
pub fn validate(structs: &[Struct]) -> Result<(), ParseError> {
    let mut names = HashSet::new();
    for s in structs {
        let err = |line: usize, message: String| ParseError {
            file: s.file.clone(),
            line,
            message: format!("struct {}: {message}", s.name),
        };
        if !names.insert(s.name.as_str()) {
            return Err(err(1, "defined twice".into()));
        }
        let mut seen: HashMap<&str, &Member> = HashMap::new();
        let mut rust_names = HashSet::new();
        for m in &s.members {
            if seen.contains_key(m.name.as_str()) {
                return Err(err(m.line, format!("member {} declared twice", m.name)));
            }
            if !rust_names.insert(rust_ident(&m.name)) {
                return Err(err(
                    m.line,
                    format!("member {} collides with another after snake_case", m.name),
                ));
            }
            if !m.is_primitive() && !structs.iter().any(|t| t.name == m.type_name) {
                return Err(err(
                    m.line,
                    format!("member {}: unknown type {}", m.name, m.type_name),
                ));
            }
            for d in &m.dims {
                if let Dim::Variable { member } = d {
                    match seen.get(member.as_str()) {
                        Some(len_m)
                            if len_m.dims.is_empty()
                                && INTEGER_TYPES.contains(&len_m.type_name.as_str()) => {}
                        Some(_) => {
                            return Err(err(
                                m.line,
                                format!(
                                    "member {}: length {member} must be a scalar integer",
                                    m.name
                                ),
                            ))
                        }
                        None => {
                            return Err(err(
                                m.line,
                                format!(
                                    "member {}: length {member} must be declared before it",
                                    m.name
                                ),
                            ))
                        }
                    }
                }
            }
            seen.insert(&m.name, m);
        }
        let mut const_names = HashSet::new();
        for c in &s.consts {
            if !const_names.insert(upper_snake(&c.name)) {
                return Err(err(1, format!("constant {} declared twice", c.name)));
            }
        }
    }
    Ok(())
}

/// One step of lcm-gen's hash: `v` is signed, `>>` sign-extends, `c` is a signed C char.
pub fn hash_update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(i64::from(c))
}

/// lcm-gen's `hash_string`: the length as one (signed, wrapping) char, then the bytes.
pub fn hash_string(mut v: i64, s: &str) -> i64 {
    v = hash_update(v, s.len() as u8 as i8);
    for b in s.bytes() {
        v = hash_update(v, b as i8);
    }
    v
}

/// lcm-gen's `lcm_struct_hash`: the base hash of one struct (nested types not included).
pub fn base_hash(s: &Struct) -> u64 {
    let mut v: i64 = 0x1234_5678;
    for m in &s.members {
        v = hash_string(v, &m.name);
        if m.is_primitive() {
            v = hash_string(v, &m.type_name);
        }
        v = hash_update(v, m.dims.len() as u8 as i8);
        for d in &m.dims {
            v = hash_update(v, d.mode());
            v = hash_string(v, d.size_text());
        }
    }
    v as u64
}

/// The fingerprint sent on the wire: `rotl1(base + sum of member-type fingerprints)`, where a type
/// already on the recursion path contributes 0 (as lcm-gen's `_hash_recursive`).
pub fn fingerprint(structs: &[Struct], name: &str) -> Option<u64> {
    fn rec<'a>(structs: &'a [Struct], name: &'a str, path: &mut Vec<&'a str>) -> Option<u64> {
        if path.contains(&name) {
            return Some(0);
        }
        let s = structs.iter().find(|s| s.name == name)?;
        path.push(name);
        let mut h = base_hash(s);
        for m in &s.members {
            if !m.is_primitive() {
                h = h.wrapping_add(rec(structs, &m.type_name, path)?);
            }
        }
        path.pop();
        Some(h.rotate_left(1))
    }
    rec(structs, name, &mut Vec::new())
}

/// `leg_control_command_lcmt` -> `LegControlCommandLcmt`.
pub fn camel_case(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut cs = p.chars();
            match cs.next() {
                Some(c) => c.to_ascii_uppercase().to_string() + cs.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

/// `omegaBody` -> `omega_body`, `R` -> `r`, `tau_ff` unchanged.
pub fn snake_case(name: &str) -> String {
    let cs: Vec<char> = name.chars().collect();
    let mut out = String::new();
    for (i, &c) in cs.iter().enumerate() {
        if c.is_ascii_uppercase() {
            let prev = if i > 0 { Some(cs[i - 1]) } else { None };
            let next = cs.get(i + 1).copied();
            let boundary = match prev {
                Some(p) if p.is_ascii_lowercase() || p.is_ascii_digit() => true,
                Some(p) if p.is_ascii_uppercase() => next.is_some_and(|n| n.is_ascii_lowercase()),
                _ => false,
            };
            if boundary && !out.ends_with('_') {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

fn upper_snake(name: &str) -> String {
    snake_case(name).to_ascii_uppercase()
}

const RUST_KEYWORDS: [&str; 39] = [
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "try",
];

fn rust_ident(name: &str) -> String {
    let s = snake_case(name);
    if matches!(s.as_str(), "self" | "crate" | "super") {
        // Not allowed as raw identifiers.
        format!("{s}_")
    } else if RUST_KEYWORDS.contains(&s.as_str()) {
        format!("r#{s}")
    } else {
        s
    }
}

fn prim_rust(t: &str) -> Option<&'static str> {
    Some(match t {
        "int8_t" => "i8",
        "int16_t" => "i16",
        "int32_t" => "i32",
        "int64_t" => "i64",
        "byte" => "u8",
        "float" => "f32",
        "double" => "f64",
        "string" => "::std::string::String",
        "boolean" => "bool",
        _ => return None,
    })
}

fn scalar_rust(m: &Member) -> String {
    prim_rust(&m.type_name)
        .map(str::to_string)
        .unwrap_or_else(|| camel_case(&m.type_name))
}

fn ty_of(scalar: &str, dims: &[Dim]) -> String {
    match dims.split_first() {
        None => scalar.to_string(),
        Some((Dim::Fixed { len, .. }, rest)) => format!("[{}; {len}]", ty_of(scalar, rest)),
        Some((Dim::Variable { .. }, rest)) => format!("::std::vec::Vec<{}>", ty_of(scalar, rest)),
    }
}

fn all_fixed(dims: &[Dim]) -> bool {
    dims.iter().all(|d| matches!(d, Dim::Fixed { .. }))
}

/// Options for [`emit_rust`].
pub struct EmitOptions<'a> {
    /// Path of the runtime crate in generated code (`::cheetah_lcm`).
    pub runtime: &'a str,
    /// If set, emit a `#[macro_export]` macro of this name that calls `$m!(Type)` for every type.
    pub registry_macro: Option<&'a str>,
}

fn doc_lines(out: &mut String, indent: &str, doc: &str) {
    for l in doc.lines() {
        let _ = writeln!(out, "{indent}/// {}", l.trim_end());
    }
}

/// Emits Rust source for all structs (validated first).
pub fn emit_rust(structs: &[Struct], opts: &EmitOptions<'_>) -> Result<String, ParseError> {
    validate(structs)?;
    let rt = opts.runtime;
    let mut o = String::new();
    o.push_str("// @generated by cheetah-lcm's codegen from .lcm files. Do not edit.\n\n");
    for s in structs {
        emit_struct(&mut o, structs, s, rt)?;
    }
    if let Some(mac) = opts.registry_macro {
        let _ = writeln!(
            o,
            "/// The generated message types, name and fingerprint, in file order."
        );
        let _ = writeln!(o, "pub const ALL_TYPES: &[{rt}::TypeInfo] = &[");
        for s in structs {
            let _ = writeln!(
                o,
                "    {rt}::TypeInfo {{ lcm_name: {:?}, rust_name: {:?}, fingerprint: {}::FINGERPRINT }},",
                s.name,
                camel_case(&s.name),
                camel_case(&s.name)
            );
        }
        o.push_str("];\n\n");
        let _ = writeln!(
            o,
            "/// Calls `$m!(Type)` once for every generated message type (for tests and tools)."
        );
        let _ = writeln!(
            o,
            "#[macro_export]\nmacro_rules! {mac} {{\n    ($m:ident) => {{"
        );
        for s in structs {
            let _ = writeln!(o, "        $m!($crate::{});", camel_case(&s.name));
        }
        o.push_str("    };\n}\n");
    }
    Ok(o)
}

fn emit_struct(o: &mut String, all: &[Struct], s: &Struct, rt: &str) -> Result<(), ParseError> {
    let rname = camel_case(&s.name);
    let fp = fingerprint(all, &s.name).ok_or_else(|| ParseError {
        file: s.file.clone(),
        line: 1,
        message: format!("cannot compute the fingerprint of {}", s.name),
    })?;
    let field = |m: &Member| rust_ident(&m.name);
    let local = |name: &str| format!("m_{}", snake_case(name));
    let length_members: HashSet<&str> = s
        .members
        .iter()
        .flat_map(|m| m.dims.iter())
        .filter_map(|d| match d {
            Dim::Variable { member } => Some(member.as_str()),
            Dim::Fixed { .. } => None,
        })
        .collect();

    // The struct.
    if !s.doc.is_empty() {
        doc_lines(o, "", &s.doc);
        o.push_str("///\n");
    }
    let _ = writeln!(
        o,
        "/// LCM type `{}` from `{}`; fingerprint `0x{fp:016x}`.",
        s.name, s.file
    );
    o.push_str("#[derive(Debug, Clone, PartialEq)]\n");
    let _ = writeln!(o, "pub struct {rname} {{");
    for m in &s.members {
        let mut doc = format!("`{} ", m.type_name);
        let _ = write!(doc, "{}", m.name);
        for d in &m.dims {
            let _ = write!(doc, "[{}]", d.size_text());
        }
        doc.push('`');
        if length_members.contains(m.name.as_str()) {
            doc.push_str(" (array length: must equal the length of the arrays it sizes)");
        }
        if let Some(d) = s.member_docs.get(&m.name) {
            doc.push_str(": ");
            doc.push_str(d);
        }
        doc_lines(o, "    ", &doc);
        let _ = writeln!(
            o,
            "    pub {}: {},",
            field(m),
            ty_of(&scalar_rust(m), &m.dims)
        );
    }
    o.push_str("}\n\n");

    // Inherent constants and forwarding methods.
    let _ = writeln!(o, "impl {rname} {{");
    let _ = writeln!(
        o,
        "    /// The LCM type name.\n    pub const LCM_TYPE_NAME: &'static str = {:?};",
        s.name
    );
    let _ = writeln!(
        o,
        "    /// The 8-byte fingerprint that starts every encoded message.\n    pub const FINGERPRINT: u64 = 0x{fp:016x};"
    );
    for c in &s.consts {
        if !c.doc.is_empty() {
            doc_lines(o, "    ", &c.doc);
        }
        let ty = prim_rust(&c.type_name).unwrap_or("i64");
        let value = if matches!(c.type_name.as_str(), "float" | "double")
            && !c.value_text.contains(['.', 'e', 'E'])
        {
            format!("{}.0", c.value_text)
        } else {
            c.value_text.trim_start_matches('+').to_string()
        };
        let _ = writeln!(
            o,
            "    /// `const {} {} = {}`\n    pub const {}: {ty} = {value};",
            c.type_name,
            c.name,
            c.value_text,
            upper_snake(&c.name)
        );
    }
    let _ = writeln!(
        o,
        "    /// Bytes needed by [`Self::encode`], fingerprint included.\n    pub fn encoded_len(&self) -> usize {{ <Self as {rt}::LcmMessage>::encoded_len(self) }}"
    );
    let _ = writeln!(
        o,
        "    /// Encodes into `buf` (fingerprint first) and returns the number of bytes written.\n    pub fn encode(&self, buf: &mut [u8]) -> ::core::result::Result<usize, {rt}::EncodeError> {{ <Self as {rt}::LcmMessage>::encode(self, buf) }}"
    );
    let _ = writeln!(
        o,
        "    /// Encodes into a new vector.\n    pub fn encode_to_vec(&self) -> ::core::result::Result<::std::vec::Vec<u8>, {rt}::EncodeError> {{ <Self as {rt}::LcmMessage>::encode_to_vec(self) }}"
    );
    let _ = writeln!(
        o,
        "    /// Decodes a whole message; trailing bytes are an error (see [`{rt}::LcmMessage::decode`]).\n    pub fn decode(data: &[u8]) -> ::core::result::Result<Self, {rt}::DecodeError> {{ <Self as {rt}::LcmMessage>::decode(data) }}"
    );
    o.push_str("}\n\n");

    // Codec: the body without the fingerprint (also how a nested struct is encoded).
    let _ = writeln!(o, "impl {rt}::wire::Codec for {rname} {{");
    // wire_len
    o.push_str("    fn wire_len(&self) -> usize {\n        #[allow(unused_mut)]\n        let mut n = 0usize;\n");
    for m in &s.members {
        let _ = writeln!(
            o,
            "        {}",
            len_stmt(&format!("&self.{}", field(m)), &m.dims, rt, 0)
        );
    }
    o.push_str("        n\n    }\n");
    // encode
    let _ = writeln!(
        o,
        "    fn encode_one(&self, enc: &mut {rt}::wire::Encoder<'_>) -> ::core::result::Result<(), {rt}::EncodeError> {{"
    );
    let _ = writeln!(o, "        let saved = enc.enter({:?});", s.name);
    for m in &s.members {
        let _ = writeln!(o, "        enc.field = {:?};", m.name);
        let _ = writeln!(
            o,
            "        {}",
            enc_stmt(
                &format!("&self.{}", field(m)),
                &m.dims,
                rt,
                &|n: &str| { format!("self.{}", rust_ident(n)) },
                0
            )
        );
    }
    o.push_str("        enc.leave(saved);\n        Ok(())\n    }\n");
    // decode
    let _ = writeln!(
        o,
        "    fn decode_one(dec: &mut {rt}::wire::Decoder<'_>) -> ::core::result::Result<Self, {rt}::DecodeError> {{"
    );
    let _ = writeln!(o, "        let saved = dec.enter({:?})?;", s.name);
    for m in &s.members {
        let _ = writeln!(o, "        dec.field = {:?};", m.name);
        let ty = ty_of(&scalar_rust(m), &m.dims);
        let _ = writeln!(
            o,
            "        let {}: {ty} = {};",
            local(&m.name),
            dec_expr(&scalar_rust(m), &m.dims, rt, &local, 0)
        );
    }
    o.push_str("        dec.leave(saved);\n        Ok(Self {\n");
    for m in &s.members {
        let _ = writeln!(o, "            {}: {},", field(m), local(&m.name));
    }
    o.push_str("        })\n    }\n");
    // zero
    o.push_str("    fn zero() -> Self {\n        Self {\n");
    for m in &s.members {
        let _ = writeln!(
            o,
            "            {}: {},",
            field(m),
            zero_expr(&scalar_rust(m), &m.dims, rt)
        );
    }
    o.push_str("        }\n    }\n}\n\n");

    // Sample: deterministic pseudo-random values with consistent array lengths.
    let _ = writeln!(o, "impl {rt}::wire::Sample for {rname} {{");
    let _ = writeln!(
        o,
        "    fn sample(rng: &mut {rt}::wire::SampleRng) -> Self {{\n        rng.depth += 1;"
    );
    for m in &s.members {
        let ty = ty_of(&scalar_rust(m), &m.dims);
        if length_members.contains(m.name.as_str()) {
            let _ = writeln!(
                o,
                "        let {}: {ty} = rng.array_len() as {ty};",
                local(&m.name)
            );
        } else {
            let _ = writeln!(
                o,
                "        let {}: {ty} = {};",
                local(&m.name),
                sample_expr(&scalar_rust(m), &m.dims, rt, &local)
            );
        }
    }
    o.push_str("        rng.depth -= 1;\n        Self {\n");
    for m in &s.members {
        let _ = writeln!(o, "            {}: {},", field(m), local(&m.name));
    }
    o.push_str("        }\n    }\n}\n\n");

    let _ = writeln!(
        o,
        "impl ::core::default::Default for {rname} {{\n    /// All numbers zero, strings empty, variable arrays empty.\n    fn default() -> Self {{ <Self as {rt}::wire::Codec>::zero() }}\n}}\n"
    );
    let _ = writeln!(
        o,
        "impl {rt}::LcmMessage for {rname} {{\n    const LCM_TYPE_NAME: &'static str = {:?};\n    const FINGERPRINT: u64 = 0x{fp:016x};\n}}\n",
        s.name
    );
    Ok(())
}

fn len_stmt(expr: &str, dims: &[Dim], rt: &str, depth: usize) -> String {
    if all_fixed(dims) {
        return format!("n += {rt}::wire::Codec::wire_len({expr});");
    }
    let item = format!("it{depth}");
    format!(
        "{{ let a{depth} = {expr}; for {item} in a{depth}.iter() {{ {} }} }}",
        len_stmt(&item, &dims[1..], rt, depth + 1)
    )
}

fn enc_stmt(
    expr: &str,
    dims: &[Dim],
    rt: &str,
    len_of: &dyn Fn(&str) -> String,
    depth: usize,
) -> String {
    if all_fixed(dims) {
        return format!("{rt}::wire::Codec::encode_one({expr}, enc)?;");
    }
    let item = format!("it{depth}");
    let check = match &dims[0] {
        Dim::Variable { member: n } => format!(
            "enc.check_len(i64::from({}), a{depth}.len(), {n:?})?; ",
            len_of(n)
        ),
        Dim::Fixed { .. } => String::new(),
    };
    format!(
        "{{ let a{depth} = {expr}; {check}for {item} in a{depth}.iter() {{ {} }} }}",
        enc_stmt(&item, &dims[1..], rt, len_of, depth + 1)
    )
}

fn dec_expr(
    scalar: &str,
    dims: &[Dim],
    rt: &str,
    local: &dyn Fn(&str) -> String,
    depth: usize,
) -> String {
    if all_fixed(dims) {
        return format!(
            "<{} as {rt}::wire::Codec>::decode_one(dec)?",
            ty_of(scalar, dims)
        );
    }
    let inner = dec_expr(scalar, &dims[1..], rt, local, depth + 1);
    match &dims[0] {
        Dim::Fixed { .. } => format!(
            "{{ let mut a{depth}: {} = {}; for s{depth} in a{depth}.iter_mut() {{ *s{depth} = {inner}; }} a{depth} }}",
            ty_of(scalar, dims),
            zero_expr(scalar, dims, rt)
        ),
        Dim::Variable { member: n } => format!(
            "{{ let n{depth} = dec.array_len(i64::from({}), {n:?})?; let mut v{depth} = ::std::vec::Vec::with_capacity(n{depth}.min(dec.remaining())); for _ in 0..n{depth} {{ v{depth}.push({inner}); }} v{depth} }}",
            local(n)
        ),
    }
}

fn zero_expr(scalar: &str, dims: &[Dim], rt: &str) -> String {
    if all_fixed(dims) {
        return format!("<{} as {rt}::wire::Codec>::zero()", ty_of(scalar, dims));
    }
    match &dims[0] {
        Dim::Fixed { .. } => format!(
            "::core::array::from_fn(|_| {})",
            zero_expr(scalar, &dims[1..], rt)
        ),
        Dim::Variable { .. } => "::std::vec::Vec::new()".to_string(),
    }
}

fn sample_expr(scalar: &str, dims: &[Dim], rt: &str, local: &dyn Fn(&str) -> String) -> String {
    if all_fixed(dims) {
        return format!(
            "<{} as {rt}::wire::Sample>::sample(rng)",
            ty_of(scalar, dims)
        );
    }
    let inner = sample_expr(scalar, &dims[1..], rt, local);
    match &dims[0] {
        Dim::Fixed { .. } => format!("::core::array::from_fn(|_| {inner})"),
        Dim::Variable { member: n } => format!(
            "(0..usize::try_from({}).unwrap_or(0)).map(|_| {inner}).collect()",
            local(n)
        ),
    }
}

/// Parses every `(file name, source)` pair and returns the structs in order, validated.
pub fn parse_all(files: &[(String, String)]) -> Result<Vec<Struct>, ParseError> {
    let mut all = Vec::new();
    for (name, src) in files {
        all.extend(parse_file(name, src)?);
    }
    validate(&all)?;
    Ok(all)
}

/// Fingerprints by struct name, for tests and tools.
pub fn fingerprints(structs: &[Struct]) -> BTreeMap<String, u64> {
    structs
        .iter()
        .filter_map(|s| fingerprint(structs, &s.name).map(|f| (s.name.clone(), f)))
        .collect()
}
