include!("../../build/link_torch.rs");

/// The doc comment of every field of the config structs, for `pbrl config keys`: written to
/// `$OUT_DIR/config_docs.rs` as (struct, field, type, doc) rows. A field without a doc comment of
/// its own shares the one before it (`hidden` / `depth` under one comment).
fn config_docs() {
    // The core sections' files, then every method's `settings.rs`, found by walking
    // `src/methods` (a new method's section needs no line here), and the rows of the
    // `MethodSettings` that `method_settings` writes from them.
    let mut files: Vec<String> = [
        "src/config/mod.rs",
        "src/io/video.rs",
        "src/agent/sac.rs",
        "src/preference/reward.rs",
        "src/preference/teacher.rs",
        "src/preference/human.rs",
    ]
    .map(String::from)
    .to_vec();
    println!("cargo:rerun-if-changed=src/methods");
    let mut settings: Vec<String> = std::fs::read_dir("src/methods")
        .unwrap_or_else(|e| panic!("config docs: src/methods: {e}"))
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("settings.rs"))
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .collect();
    settings.sort();
    let mut rows = method_settings(&settings);
    files.extend(settings);
    for f in &files {
        println!("cargo:rerun-if-changed={f}");
        // A moved file must fail the build, not leave keys without docs.
        let text = std::fs::read_to_string(f).unwrap_or_else(|e| panic!("config docs: {f}: {e}"));
        let mut current: Option<String> = None;
        let (mut doc, mut last) = (Vec::<String>::new(), String::new());
        for line in text.lines() {
            let t = line.trim();
            if let Some(rest) = t.strip_prefix("pub struct ") {
                if t.ends_with('{') {
                    current = rest.split([' ', '{', '<']).next().map(String::from);
                    doc.clear();
                    last.clear();
                }
                continue;
            }
            let Some(name) = &current else { continue };
            if t == "}" {
                current = None;
            } else if let Some(d) = t.strip_prefix("///") {
                doc.push(d.trim().to_string());
            } else if let Some(field) = t.strip_prefix("pub ").and_then(|r| r.split_once(':')) {
                if !doc.is_empty() {
                    last = doc.join(" ");
                    doc.clear();
                }
                let ty = field.1.trim().trim_end_matches(',').to_string();
                rows.push(format!(
                    "({:?}, {:?}, {:?}, {:?}),",
                    name,
                    field.0.trim(),
                    ty,
                    last
                ));
            } else if t.starts_with("#[") || t.is_empty() {
            } else {
                doc.clear();
            }
        }
    }
    let out = std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into());
    let body = format!(
        "/// (struct, field, type, doc comment) of every config field.\npub const FIELD_DOCS: &[(&str, &str, &str, &str)] = &[\n{}\n];\n",
        rows.join("\n")
    );
    let _ = std::fs::write(std::path::Path::new(&out).join("config_docs.rs"), body);
}

/// The methods' config sections as one struct, `MethodSettings`, written to
/// `$OUT_DIR/method_settings.rs` (included by `src/methods/settings.rs`): a field per folder of
/// `src/methods` with a `settings.rs`, named after the folder (the config file's section) and of
/// the type of that file's first `pub struct`, documented by that struct's doc comment. So a
/// method's section is declared in its own folder only. Returns the fields' `FIELD_DOCS` rows.
fn method_settings(files: &[String]) -> Vec<String> {
    let (mut fields, mut rows, mut fills) = (Vec::new(), Vec::new(), Vec::new());
    for f in files {
        let text =
            std::fs::read_to_string(f).unwrap_or_else(|e| panic!("method settings: {f}: {e}"));
        let folder = std::path::Path::new(f)
            .parent()
            .and_then(|d| d.file_name())
            .and_then(|n| n.to_str())
            .unwrap_or_else(|| panic!("method settings: {f}: no folder name"))
            .to_string();
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        let at = lines
            .iter()
            .position(|l| l.starts_with("pub struct ") && l.ends_with('{'))
            .unwrap_or_else(|| panic!("method settings: {f} declares no `pub struct`"));
        let name = lines[at]["pub struct ".len()..]
            .split([' ', '{', '<'])
            .next()
            .unwrap_or_default()
            .to_string();
        let mut doc = Vec::new();
        for l in lines[..at].iter().rev() {
            if let Some(d) = l.strip_prefix("///") {
                doc.push(d.trim().to_string());
            } else if !l.starts_with("#[") {
                break;
            }
        }
        doc.reverse();
        let doc = doc.join(" ");
        let ty = format!("crate::methods::{folder}::settings::{name}");
        fields.push(format!("    /// {doc}\n    pub {folder}: {ty},"));
        fills.push(format!(
            "        Settings::fill_every_key(&mut self.{folder});"
        ));
        rows.push(format!(
            "({:?}, {:?}, {:?}, {:?}),",
            "MethodSettings", folder, ty, doc
        ));
    }
    let body = format!(
        "/// Every method's own config section (`[qpa]`, `[ppe]`, …), a field per folder of\n\
         /// `src/methods` with a `settings.rs` (written by build.rs).\n\
         #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]\n\
         #[serde(default)]\n\
         pub struct MethodSettings {{\n{}\n}}\n\n\
         impl MethodSettings {{\n    /// Every section's optional settings filled.\n    \
         fn fill_each(&mut self) {{\n{}\n    }}\n}}\n",
        fields.join("\n"),
        fills.join("\n")
    );
    let out = std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into());
    let _ = std::fs::write(std::path::Path::new(&out).join("method_settings.rs"), body);
    rows
}

fn main() {
    config_docs();
    link_torch();
}
