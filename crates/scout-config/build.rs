//! Collects the doc comments of the config structs in `scout-types/src/config/*.rs`, so that
//! the generated `config/scout.toml` explains every key in the words of the code that owns it
//! (and cannot drift from it). Output: `$OUT_DIR/field_docs.rs` with two tables,
//! `FIELD_DOCS` (`section.field` -> doc) and `VARIANT_DOCS` (`Type::Variant` -> doc).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default())
        .join("../scout-types/src/config");
    println!("cargo:rerun-if-changed={}", dir.display());

    // struct -> [(field, type, doc)], enum -> doc, "Enum::Variant" -> doc
    let mut structs: BTreeMap<String, Vec<(String, String, String)>> = BTreeMap::new();
    let mut types: BTreeMap<String, String> = BTreeMap::new();
    let mut variants: BTreeMap<String, String> = BTreeMap::new();
    // struct -> the module doc of its file (the section's description when the struct has none)
    let mut module_docs: BTreeMap<String, String> = BTreeMap::new();

    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    for file in files {
        println!("cargo:rerun-if-changed={}", file.display());
        let Ok(text) = std::fs::read_to_string(&file) else {
            continue;
        };
        let module_doc: String = text
            .lines()
            .map_while(|l| l.trim().strip_prefix("//!"))
            .map(str::trim)
            .take_while(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join(" ");
        let mut doc: Vec<String> = Vec::new();
        let mut current: Option<(bool, String)> = None; // (is_enum, name)
        for line in text.lines() {
            let t = line.trim();
            if let Some(d) = t.strip_prefix("///") {
                doc.push(d.trim().to_owned());
                continue;
            }
            if t.starts_with("#[") {
                continue;
            }
            let joined = doc.join(" ");
            doc.clear();
            if let Some(rest) = t.strip_prefix("pub struct ") {
                let name = ident(rest);
                types.insert(name.clone(), joined);
                module_docs.insert(name.clone(), module_doc.clone());
                current = Some((false, name));
            } else if let Some(rest) = t.strip_prefix("pub enum ") {
                let name = ident(rest);
                types.insert(name.clone(), joined);
                current = Some((true, name));
            } else if t == "}" {
                current = None;
            } else if let Some((is_enum, name)) = &current {
                if *is_enum {
                    let v = ident(t);
                    if !v.is_empty() {
                        variants.insert(format!("{name}::{v}"), joined);
                    }
                } else if let Some((field, ty)) =
                    t.strip_prefix("pub ").and_then(|rest| rest.split_once(':'))
                {
                    let ty = ty.trim().trim_end_matches(',').to_owned();
                    structs.entry(name.clone()).or_default().push((
                        field.trim().to_owned(),
                        ty,
                        joined,
                    ));
                }
            }
        }
    }

    let mut out = String::from("pub(crate) const FIELD_DOCS: &[(&str, &str, &str)] = &[\n");
    for (section, ty, _) in structs.get("Config").cloned().unwrap_or_default() {
        for (field, fty, doc) in structs.get(&ty).cloned().unwrap_or_default() {
            let doc = if doc.is_empty() {
                types.get(&fty).cloned().unwrap_or_default()
            } else {
                doc
            };
            let _ = writeln!(
                out,
                "    ({:?}, {:?}, {:?}),",
                format!("{section}.{field}"),
                fty,
                doc
            );
        }
    }
    out.push_str("];\n\npub(crate) const SECTION_DOCS: &[(&str, &str)] = &[\n");
    for (section, ty, doc) in structs.get("Config").cloned().unwrap_or_default() {
        let doc = [
            Some(doc),
            types.get(&ty).cloned(),
            module_docs.get(&ty).cloned(),
        ]
        .into_iter()
        .flatten()
        .find(|d| !d.is_empty())
        .unwrap_or_default();
        let _ = writeln!(out, "    ({section:?}, {doc:?}),");
    }
    out.push_str("];\n\npub(crate) const VARIANT_DOCS: &[(&str, &str)] = &[\n");
    for (v, doc) in &variants {
        let _ = writeln!(out, "    ({v:?}, {doc:?}),");
    }
    out.push_str("];\n");

    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap_or_default());
    let _ = std::fs::write(out_dir.join("field_docs.rs"), out);
}

fn ident(s: &str) -> String {
    s.chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}
