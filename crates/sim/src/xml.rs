//! The few MJCF edits dm_control makes to its models before compiling them (quadruped's
//! `make_model`), done on the text, plus inlining of `<include file=…/>`. Enough for the suite's
//! hand-written XML; not a general XML library.

use std::path::Path;

use crate::error::{Result, SimError};

fn edit_err(task: &str, message: String) -> SimError {
    SimError::XmlEdit {
        task: task.to_string(),
        message,
    }
}

/// Byte range of the start tag `<tag …>` whose `name` attribute is `name`.
fn find_start_tag(xml: &str, tag: &str, name: &str) -> Option<(usize, usize)> {
    let open = format!("<{tag}");
    let wanted = format!("name=\"{name}\"");
    let mut from = 0;
    while let Some(rel) = xml[from..].find(&open) {
        let start = from + rel;
        let after = start + open.len();
        let boundary = xml[after..]
            .chars()
            .next()
            .is_some_and(|c| c.is_whitespace() || c == '/' || c == '>');
        let end = xml[start..].find('>').map(|e| start + e + 1)?;
        if boundary
            && xml[start..end]
                .split_whitespace()
                .any(|a| a.trim_end_matches(['/', '>']) == wanted)
        {
            return Some((start, end));
        }
        from = after;
    }
    None
}

/// Byte range of the whole element (start tag to matching end tag) `<tag name="name" …>`.
fn find_element(xml: &str, tag: &str, name: &str) -> Option<(usize, usize)> {
    let (start, start_end) = find_start_tag(xml, tag, name)?;
    if xml[..start_end].ends_with("/>") {
        return Some((start, start_end));
    }
    let open = format!("<{tag}");
    let close = format!("</{tag}>");
    let mut depth = 1usize;
    let mut pos = start_end;
    while depth > 0 {
        let next_close = pos + xml[pos..].find(&close)?;
        let next_open = xml[pos..].find(&open).map(|o| pos + o);
        match next_open {
            Some(o) if o < next_close => {
                let tag_end = o + xml[o..].find('>')? + 1;
                if !xml[..tag_end].ends_with("/>") {
                    depth += 1;
                }
                pos = tag_end;
            }
            _ => {
                depth -= 1;
                pos = next_close + close.len();
            }
        }
    }
    Some((start, pos))
}

/// Removes the element `<tag name="name" …>…</tag>` (children included).
pub fn remove_named(xml: &str, task: &str, tag: &str, name: &str) -> Result<String> {
    let (a, b) = find_element(xml, tag, name)
        .ok_or_else(|| edit_err(task, format!("no <{tag} name=\"{name}\"> element")))?;
    Ok(format!("{}{}", &xml[..a], &xml[b..]))
}

/// Removes every self-closing `<tag …/>` element.
pub fn remove_all_empty(xml: &str, tag: &str) -> String {
    let open = format!("<{tag}");
    let mut out = String::with_capacity(xml.len());
    let mut rest = xml;
    while let Some(i) = rest.find(&open) {
        let after = &rest[i + open.len()..];
        let is_tag = after.chars().next().is_some_and(|c| c.is_whitespace());
        match (is_tag, after.find("/>")) {
            (true, Some(e)) if !after[..e].contains('>') => {
                out.push_str(&rest[..i]);
                rest = &after[e + 2..];
            }
            _ => {
                out.push_str(&rest[..i + open.len()]);
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Sets attribute `attr` of `<tag name="name" …>` to `value` (replacing it if present).
pub fn set_attr(
    xml: &str,
    task: &str,
    tag: &str,
    name: &str,
    attr: &str,
    value: &str,
) -> Result<String> {
    let (a, b) = find_start_tag(xml, tag, name)
        .ok_or_else(|| edit_err(task, format!("no <{tag} name=\"{name}\"> element")))?;
    let start_tag = &xml[a..b];
    let key = format!(" {attr}=\"");
    let new_tag = if let Some(k) = start_tag.find(&key) {
        let v0 = k + key.len();
        let v1 = v0
            + start_tag[v0..]
                .find('"')
                .ok_or_else(|| edit_err(task, format!("unterminated {attr}")))?;
        format!("{}{}{}", &start_tag[..v0], value, &start_tag[v1..])
    } else {
        let insert = start_tag.len() - if start_tag.ends_with("/>") { 2 } else { 1 };
        format!(
            "{} {attr}=\"{value}\"{}",
            &start_tag[..insert],
            &start_tag[insert..]
        )
    };
    Ok(format!("{}{}{}", &xml[..a], new_tag, &xml[b..]))
}

/// Replaces each `<include file="F"/>` by the children of F's `<mujoco>` root, as MuJoCo's
/// compiler does, so the model can be compiled from a string.
pub fn inline_includes(xml: &str, task: &str, base: &Path) -> Result<String> {
    let mut out = String::with_capacity(xml.len() * 2);
    let mut rest = xml;
    while let Some(i) = rest.find("<include") {
        out.push_str(&rest[..i]);
        let end = rest[i..]
            .find("/>")
            .map(|e| i + e + 2)
            .ok_or_else(|| edit_err(task, "unterminated <include".into()))?;
        let tag = &rest[i..end];
        let f0 = tag
            .find("file=\"")
            .ok_or_else(|| edit_err(task, format!("{tag} has no file")))?
            + 6;
        let f1 = f0
            + tag[f0..]
                .find('"')
                .ok_or_else(|| edit_err(task, format!("{tag} is malformed")))?;
        let path = base.join(&tag[f0..f1]);
        let text = std::fs::read_to_string(&path).map_err(|source| SimError::Io {
            path: path.clone(),
            source,
        })?;
        let body_start = text
            .find("<mujoco")
            .and_then(|m| text[m..].find('>').map(|e| m + e + 1));
        let body_end = text.rfind("</mujoco>");
        match (body_start, body_end) {
            (Some(a), Some(b)) if a <= b => out.push_str(&text[a..b]),
            _ => {
                return Err(edit_err(
                    task,
                    format!("{} has no <mujoco> root", path.display()),
                ));
            }
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<mujoco><worldbody>
  <geom name="floor" size="1 1 .5"/>
  <geom name="floorish" size="2"/>
  <body name="ball" pos="0 0 3"><body name="inner"><geom name="g"/></body><geom name="h"/></body>
  <body name="keep"/>
</worldbody><sensor><rangefinder name="a" site="s"/><force name="f" site="s"/><rangefinder name="b" site="t"/></sensor></mujoco>"#;

    #[test]
    fn removes_nested_element_and_only_it() {
        let out = remove_named(XML, "t", "body", "ball").unwrap();
        assert!(!out.contains("inner") && !out.contains("name=\"h\""));
        assert!(out.contains("<body name=\"keep\"/>"));
        assert!(remove_named(XML, "t", "body", "nope").is_err());
    }

    #[test]
    fn removes_every_empty_tag_of_a_kind() {
        let out = remove_all_empty(XML, "rangefinder");
        assert!(!out.contains("rangefinder"));
        assert!(out.contains("<force name=\"f\" site=\"s\"/>"));
    }

    #[test]
    fn sets_attribute_on_exact_name() {
        let out = set_attr(XML, "t", "geom", "floor", "size", "10 10 .5").unwrap();
        assert!(out.contains("<geom name=\"floor\" size=\"10 10 .5\"/>"));
        assert!(out.contains("<geom name=\"floorish\" size=\"2\"/>"));
        let out = set_attr(XML, "t", "body", "keep", "pos", "1 2 3").unwrap();
        assert!(out.contains("<body name=\"keep\" pos=\"1 2 3\"/>"));
    }
}
