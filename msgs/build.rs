//! Generates the Rust types of `crl_msgs` (and of the standard interfaces it uses,
//! in `deps/`) from the `.msg`, `.srv` and `.action` files, so those files are the
//! single source of truth for Rust and for colcon/rclpy alike.
//!
//! Each message becomes a serde struct (CDR-compatible field order) with its ROS 2
//! type name, its DDS type name (`pkg::msg::dds_::Type_`) and its full `ros2msg`
//! definition (nested definitions appended, as MCAP and rosbag2 expect), and
//! its REP-2011 type hash (`RIHS01_...`, [`type_hash`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
enum Len {
    Scalar,
    Unbounded,
    /// `T[<=N]`: a sequence on the wire (a Vec here, the bound not enforced),
    /// kept for the type hash. Only the standard interfaces in `deps/` use it.
    Bounded(usize),
    Fixed(usize),
}

#[derive(Debug, Clone)]
struct Field {
    ty: String, // primitive name, or "pkg/Type"
    len: Len,
    name: String,
    default: Option<String>,
}

#[derive(Debug, Clone)]
struct Constant {
    ty: String,
    name: String,
    value: String,
}

#[derive(Debug, Clone)]
struct Msg {
    pkg: String,
    kind: &'static str, // msg, srv, action
    name: String,       // e.g. Observation, SwitchTask_Request
    fields: Vec<Field>,
    constants: Vec<Constant>,
    text: String, // the definition text of this part
}

const PRIMITIVES: &[(&str, &str)] = &[
    ("bool", "bool"),
    ("byte", "u8"),
    ("char", "u8"),
    ("int8", "i8"),
    ("uint8", "u8"),
    ("int16", "i16"),
    ("uint16", "u16"),
    ("int32", "i32"),
    ("uint32", "u32"),
    ("int64", "i64"),
    ("uint64", "u64"),
    ("float32", "f32"),
    ("float64", "f64"),
    ("string", "String"),
    ("wstring", "String"),
];

fn primitive(ty: &str) -> Option<&'static str> {
    let base = ty.split("<=").next().unwrap_or(ty);
    PRIMITIVES.iter().find(|(r, _)| *r == base).map(|(_, rs)| *rs)
}

fn strip_comment(line: &str) -> &str {
    // '#' inside a quoted string constant is kept.
    let mut in_quote = None;
    for (i, c) in line.char_indices() {
        match (c, in_quote) {
            ('"' | '\'', None) => in_quote = Some(c),
            (q, Some(open)) if q == open => in_quote = None,
            ('#', None) => return &line[..i],
            _ => {}
        }
    }
    line
}

fn parse_part(pkg: &str, kind: &'static str, name: &str, text: &str, file: &Path) -> Msg {
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    // The definition text as stored (MCAP schemas, the type-hash oracle's
    // input): in an action's parts a same-package message is written
    // `pkg/Type`, since readers resolve a bare name against `pkg/action/`.
    let mut stored = String::new();
    for (n, raw) in text.lines().enumerate() {
        let line = strip_comment(raw).trim();
        let first = line.split_whitespace().next().unwrap_or("");
        let base = first.split('[').next().unwrap_or(first);
        if kind == "action" && !base.is_empty() && primitive(base).is_none() && !base.contains('/') && base != "Header"
        {
            let at = raw.find(first).unwrap_or(0);
            stored.push_str(&format!("{}{pkg}/{}\n", &raw[..at], &raw[at..]));
        } else {
            stored.push_str(raw);
            stored.push('\n');
        }
        if line.is_empty() {
            continue;
        }
        let fail = |why: &str| -> ! { panic!("{}:{}: {why}: {raw:?}", file.display(), n + 1) };
        let (ty_full, rest) = line.split_once(char::is_whitespace).unwrap_or_else(|| fail("expected `type name`"));
        let rest = rest.trim();
        if let Some((cname, value)) = rest.split_once('=') {
            constants.push(Constant {
                ty: ty_full.to_string(),
                name: cname.trim().to_string(),
                value: value.trim().to_string(),
            });
            continue;
        }
        let (fname, default) = match rest.split_once(char::is_whitespace) {
            Some((f, d)) => (f, Some(d.trim().to_string())),
            None => (rest, None),
        };
        let (base, len) = match ty_full.find('[') {
            None => (ty_full, Len::Scalar),
            Some(i) => {
                let inner = &ty_full[i + 1..ty_full.len() - 1];
                let len = if inner.is_empty() {
                    Len::Unbounded
                } else if let Some(bound) = inner.strip_prefix("<=") {
                    // The generated Vec does not hold the bound, so a decoded
                    // message could exceed it unnoticed: our own interfaces do
                    // not use them; standard ones are mirrored as written.
                    if pkg == "crl_msgs" {
                        fail("bounded sequences (T[<=N]) are not supported; use T[] and check the length in the node")
                    }
                    Len::Bounded(bound.parse().unwrap_or_else(|_| fail("bad sequence bound")))
                } else {
                    Len::Fixed(inner.parse().unwrap_or_else(|_| fail("bad array size")))
                };
                (&ty_full[..i], len)
            }
        };
        let ty = if primitive(base).is_some() {
            base.split("<=").next().unwrap_or(base).to_string()
        } else if base.contains('/') {
            base.to_string()
        } else if base == "Header" {
            "std_msgs/Header".to_string()
        } else {
            format!("{pkg}/{base}")
        };
        if let Len::Fixed(n) = len {
            if n > 32 {
                fail("fixed arrays longer than 32 are not supported (serde limit); use a sequence");
            }
        }
        fields.push(Field { ty, len, name: fname.to_string(), default });
    }
    Msg { pkg: pkg.into(), kind, name: name.into(), fields, constants, text: stored.trim_end().to_string() + "\n" }
}

fn parse_file(pkg: &str, path: &Path) -> Vec<Msg> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_else(|| panic!("bad file name {}", path.display()));
    let ext = path.extension().and_then(|s| s.to_str()).unwrap_or("");
    // A part may be empty, the file then starting with its separator (rosbag2_interfaces/srv/Pause: "---").
    let text = format!("\n{text}");
    let parts: Vec<&str> = text.split("\n---").map(|p| p.strip_prefix('\n').unwrap_or(p)).collect();
    let parts: Vec<String> =
        parts.iter().map(|p| p.lines().filter(|l| l.trim() != "---").collect::<Vec<_>>().join("\n")).collect();
    match ext {
        "msg" => vec![parse_part(pkg, "msg", stem, &parts[0], path)],
        "srv" => {
            assert_eq!(parts.len(), 2, "{}: a service has a request and a response", path.display());
            vec![
                parse_part(pkg, "srv", &format!("{stem}_Request"), &parts[0], path),
                parse_part(pkg, "srv", &format!("{stem}_Response"), &parts[1], path),
            ]
        }
        "action" => {
            assert_eq!(parts.len(), 3, "{}: an action has a goal, a result and feedback", path.display());
            vec![
                parse_part(pkg, "action", &format!("{stem}_Goal"), &parts[0], path),
                parse_part(pkg, "action", &format!("{stem}_Result"), &parts[1], path),
                parse_part(pkg, "action", &format!("{stem}_Feedback"), &parts[2], path),
            ]
        }
        _ => Vec::new(),
    }
}

fn rust_ident(name: &str) -> String {
    const KEYWORDS: &[&str] = &["type", "move", "ref", "match", "loop", "fn", "struct", "impl", "self", "mod", "use"];
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

fn rust_path(ty: &str, msgs: &BTreeMap<String, Msg>) -> String {
    if let Some(p) = primitive(ty) {
        return p.to_string();
    }
    let msg = msgs.get(ty).unwrap_or_else(|| panic!("unknown message type {ty}"));
    format!("crate::{}::{}::{}", msg.pkg, msg.kind, msg.name)
}

fn field_type(f: &Field, msgs: &BTreeMap<String, Msg>) -> String {
    let t = rust_path(&f.ty, msgs);
    match f.len {
        Len::Scalar => t,
        Len::Unbounded | Len::Bounded(_) => format!("Vec<{t}>"),
        Len::Fixed(n) => format!("[{t}; {n}]"),
    }
}

/// `uint8[]` / `byte[]` (a `Vec<u8>`): serialised as one byte string
/// (`crate::octets`), the same CDR bytes as element by element.
fn is_octet_sequence(f: &Field) -> bool {
    matches!(f.len, Len::Unbounded | Len::Bounded(_)) && primitive(&f.ty) == Some("u8")
}

fn literal(ty: &str, value: &str) -> String {
    match primitive(ty) {
        Some("String") => {
            let v = value.trim_matches(|c| c == '"' || c == '\'');
            format!("{v:?}.to_string()")
        }
        Some("bool") => (value == "true" || value == "True" || value == "1").to_string(),
        Some(t @ ("f32" | "f64")) => {
            if value.contains('.') || value.contains('e') {
                format!("{value}_{t}")
            } else {
                format!("{value}.0_{t}")
            }
        }
        Some(t) => format!("{value}_{t}"),
        None => panic!("default value for non-primitive {ty}"),
    }
}

fn const_type(ty: &str) -> String {
    match primitive(ty) {
        Some("String") => "&'static str".to_string(),
        Some(t) => t.to_string(),
        None => panic!("constant of non-primitive type {ty}"),
    }
}

fn const_literal(ty: &str, value: &str) -> String {
    match primitive(ty) {
        Some("String") => format!("{:?}", value.trim_matches(|c| c == '"' || c == '\'')),
        _ => literal(ty, value),
    }
}

/// The key a message is known by in field types: `pkg/Type` for messages,
/// `pkg/srv/Type_Request` etc. for the parts of services and actions.
fn key(m: &Msg) -> String {
    if m.kind == "msg" {
        format!("{}/{}", m.pkg, m.name)
    } else {
        format!("{}/{}/{}", m.pkg, m.kind, m.name)
    }
}

/// `pkg/kind/Name` of the message a field type key names.
fn ros_name(key: &str, msgs: &BTreeMap<String, Msg>) -> String {
    let m = &msgs[key];
    format!("{}/{}/{}", m.pkg, m.kind, m.name)
}

/// One type's description as REP-2011 hashes it
/// (type_description_interfaces/msg/IndividualTypeDescription without default
/// values), in rosidl's JSON form: keys in field order, `", "` and `": "`.
fn individual_description(m: &Msg, msgs: &BTreeMap<String, Msg>) -> String {
    // type_description_interfaces/msg/FieldType ids.
    let base_id = |ty: &str| -> u8 {
        match ty {
            "int8" => 2,
            "uint8" => 3,
            "int16" => 4,
            "uint16" => 5,
            "int32" => 6,
            "uint32" => 7,
            "int64" => 8,
            "uint64" => 9,
            "float32" => 10,
            "float64" => 11,
            "char" => 13,
            "wchar" => 14,
            "bool" => 15,
            "byte" => 16,
            "string" => 17,
            "wstring" => 18,
            _ => 1, // a nested type
        }
    };
    let field = |name: &str, ty: &str, len: &Len| -> String {
        let (offset, capacity) = match len {
            Len::Scalar => (0, 0),
            Len::Fixed(n) => (48, *n),
            Len::Bounded(n) => (96, *n),
            Len::Unbounded => (144, 0),
        };
        let id = base_id(ty);
        let nested = if id == 1 { ros_name(ty, msgs) } else { String::new() };
        format!(
            "{{\"name\": \"{name}\", \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": 0, \"nested_type_name\": \"{nested}\"}}}}",
            id + offset
        )
    };
    let fields: Vec<String> = if m.fields.is_empty() {
        // rosidl's placeholder of an empty message is part of its description.
        vec![field("structure_needs_at_least_one_member", "uint8", &Len::Scalar)]
    } else {
        m.fields.iter().map(|f| field(&f.name, &f.ty, &f.len)).collect()
    };
    format!("{{\"type_name\": \"{}/{}/{}\", \"fields\": [{}]}}", m.pkg, m.kind, m.name, fields.join(", "))
}

/// The REP-2011 type hash: `RIHS01_` and the SHA-256 of the JSON of the
/// type's description with every type it refers to (transitively, sorted by
/// name), as rosidl_generator_type_description computes it.
fn type_hash(m: &Msg, msgs: &BTreeMap<String, Msg>) -> String {
    use sha2::Digest as _;
    let mut referenced = BTreeMap::new();
    let mut stack: Vec<String> = m.fields.iter().filter(|f| primitive(&f.ty).is_none()).map(|f| f.ty.clone()).collect();
    while let Some(dep) = stack.pop() {
        let name = ros_name(&dep, msgs);
        if referenced.contains_key(&name) {
            continue;
        }
        let d = &msgs[&dep];
        stack.extend(d.fields.iter().filter(|f| primitive(&f.ty).is_none()).map(|f| f.ty.clone()));
        referenced.insert(name, individual_description(d, msgs));
    }
    let json = format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        individual_description(m, msgs),
        referenced.into_values().collect::<Vec<_>>().join(", ")
    );
    let digest = sha2::Sha256::digest(json.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("RIHS01_{hex}")
}

fn full_definition(m: &Msg, msgs: &BTreeMap<String, Msg>) -> String {
    let mut out = m.text.clone();
    let mut seen = Vec::<String>::new();
    let mut stack: Vec<String> = m.fields.iter().filter(|f| primitive(&f.ty).is_none()).map(|f| f.ty.clone()).collect();
    stack.reverse();
    while let Some(dep) = stack.pop() {
        if seen.contains(&dep) {
            continue;
        }
        seen.push(dep.clone());
        let d = &msgs[&dep];
        let _ = write!(out, "{}\nMSG: {}\n{}", "=".repeat(80), dep, d.text);
        let mut nested: Vec<String> =
            d.fields.iter().filter(|f| primitive(&f.ty).is_none()).map(|f| f.ty.clone()).collect();
        nested.reverse();
        stack.extend(nested);
    }
    out
}

fn collect(dir: &Path, pkg: &str, out: &mut Vec<Msg>) {
    for sub in ["msg", "srv", "action"] {
        let d = dir.join(sub);
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        let mut files: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        files.sort();
        for f in files {
            println!("cargo:rerun-if-changed={}", f.display());
            out.extend(parse_file(pkg, &f));
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    let deps = root.join("deps");
    let mut dep_pkgs: Vec<PathBuf> =
        std::fs::read_dir(&deps).expect("msgs/deps").filter_map(|e| e.ok().map(|e| e.path())).collect();
    dep_pkgs.sort();
    for p in &dep_pkgs {
        let pkg = p.file_name().and_then(|s| s.to_str()).expect("package name").to_string();
        collect(p, &pkg, &mut all);
    }
    collect(&root, "crl_msgs", &mut all);
    println!("cargo:rerun-if-changed=deps");
    println!("cargo:rerun-if-changed=msg");
    println!("cargo:rerun-if-changed=srv");
    println!("cargo:rerun-if-changed=action");

    let msgs: BTreeMap<String, Msg> = all.iter().map(|m| (key(m), m.clone())).collect();
    // Same-package references inside services/actions name plain messages.
    let mut by_module: BTreeMap<(String, &'static str), Vec<&Msg>> = BTreeMap::new();
    for m in &all {
        by_module.entry((m.pkg.clone(), m.kind)).or_default().push(m);
    }

    let mut code = String::from("// @generated by msgs/build.rs from the .msg/.srv/.action files; do not edit.\n");
    let mut current_pkg = String::new();
    for ((pkg, kind), list) in &by_module {
        if *pkg != current_pkg {
            if !current_pkg.is_empty() {
                code.push_str("}\n");
            }
            let _ = writeln!(code, "#[allow(non_camel_case_types, clippy::all)]\npub mod {pkg} {{");
            current_pkg = pkg.clone();
        }
        let _ = writeln!(code, "pub mod {kind} {{");
        for m in list {
            let ty_name = format!("{}/{}/{}", m.pkg, m.kind, m.name);
            let dds = format!("{}::{}::dds_::{}_", m.pkg, m.kind, m.name);
            let doc = m
                .text
                .lines()
                .take_while(|l| l.starts_with('#'))
                .map(|l| l.trim_start_matches('#').trim())
                .collect::<Vec<_>>()
                .join(" ");
            if !doc.is_empty() {
                let _ = writeln!(code, "/// {doc}");
            }
            let _ = writeln!(code, "#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]");
            let _ = writeln!(code, "pub struct {} {{", m.name);
            for f in &m.fields {
                if is_octet_sequence(f) {
                    let _ = writeln!(code, "    #[serde(with = \"crate::octets\")]");
                }
                let _ = writeln!(code, "    pub {}: {},", rust_ident(&f.name), field_type(f, &msgs));
            }
            if m.fields.is_empty() {
                // ROS 2 gives empty messages one uint8 placeholder so CDR has a body.
                let _ = writeln!(code, "    pub structure_needs_at_least_one_member: u8,");
            }
            code.push_str("}\n");
            let _ = writeln!(code, "impl Default for {} {{\n    fn default() -> Self {{\n        Self {{", m.name);
            for f in &m.fields {
                let value = match (&f.default, &f.len) {
                    (Some(d), Len::Scalar) => literal(&f.ty, d),
                    _ => "Default::default()".to_string(),
                };
                let _ = writeln!(code, "            {}: {value},", rust_ident(&f.name));
            }
            if m.fields.is_empty() {
                code.push_str("            structure_needs_at_least_one_member: 0,\n");
            }
            code.push_str("        }\n    }\n}\n");
            let _ = writeln!(code, "impl {} {{", m.name);
            for c in &m.constants {
                let _ = writeln!(
                    code,
                    "    pub const {}: {} = {};",
                    c.name,
                    const_type(&c.ty),
                    const_literal(&c.ty, &c.value)
                );
            }
            code.push_str("}\n");
            let _ = writeln!(
                code,
                "impl crate::RosMessage for {} {{\n    const TYPE_NAME: &'static str = {ty_name:?};\n    const DDS_TYPE_NAME: &'static str = {dds:?};\n    const DEFINITION: &'static str = {:?};\n    const TYPE_HASH: &'static str = {:?};\n}}",
                m.name,
                full_definition(m, &msgs),
                type_hash(m, &msgs)
            );
        }
        code.push_str("}\n");
    }
    if !current_pkg.is_empty() {
        code.push_str("}\n");
    }
    // A table of every type, for tools (the recorder's schema registry).
    code.push_str("/// Every generated type: (ROS 2 type name, DDS type name, full definition).\npub static ALL_TYPES: &[(&str, &str, &str)] = &[\n");
    for m in &all {
        let path = format!("crate::{}::{}::{}", m.pkg, m.kind, m.name);
        let _ = writeln!(
            code,
            "    (<{path} as crate::RosMessage>::TYPE_NAME, <{path} as crate::RosMessage>::DDS_TYPE_NAME, <{path} as crate::RosMessage>::DEFINITION),"
        );
    }
    code.push_str("];\n");
    code.push_str("/// Every generated type's (ROS 2 type name, REP-2011 type hash).\npub static ALL_TYPE_HASHES: &[(&str, &str)] = &[\n");
    for m in &all {
        let path = format!("crate::{}::{}::{}", m.pkg, m.kind, m.name);
        let _ =
            writeln!(code, "    (<{path} as crate::RosMessage>::TYPE_NAME, <{path} as crate::RosMessage>::TYPE_HASH),");
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR")).join("generated.rs");
    std::fs::write(&out, code).expect("write generated.rs");
}
