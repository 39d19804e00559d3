include!("../../build/link_torch.rs");

/// The doc comment of every field of the config structs, for `pbrl config keys`: written to
/// `$OUT_DIR/config_docs.rs` as (struct, field, type, doc) rows. A field without a doc comment of
/// its own shares the one before it (`hidden` / `depth` under one comment).
fn config_docs() {
    // The core sections' files, then the methods' sections together (MethodSettings) and every
    // method's `settings.rs`, found by walking `src/methods` (a new method's section needs no
    // line here).
    let mut files: Vec<String> = [
        "src/config/mod.rs",
        "src/io/video.rs",
        "src/agent/sac.rs",
        "src/preference/reward.rs",
        "src/preference/teacher.rs",
        "src/preference/human.rs",
        "src/methods/settings.rs",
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
    files.extend(settings);
    let mut rows = Vec::new();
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

fn main() {
    config_docs();
    link_torch();
}
