//! Where in a scene file a parse error is: the key and its own line.
//!
//! Tables with a `kind` (`[chain]`, `[left.motion]`, `[[force]]`, …) are
//! read through serde's tagged enums, which buffer the table and report a
//! wrong type or an unknown key at the table's header. Such an error is
//! put back on the line of the key it is about, and names the key.

/// The text of TOML error `e` of scene `text`, on the line of the key it
/// is about where the parser could only point at a table's header.
pub(super) fn message(text: &str, e: &toml::de::Error) -> String {
    let plain = || e.to_string().trim_end().to_string();
    let Some(span) = e.span() else {
        return plain();
    };
    let Some(header) = header_at(text, span.start) else {
        return plain();
    };
    let msg = e.message().trim_end();
    let Some((line_no, line, col, len, key)) = find_key(&header, msg) else {
        return plain();
    };
    let w = line_no.to_string().len();
    let pad = " ".repeat(w);
    format!(
        "TOML parse error at line {line_no}, column {col}\n{pad} |\n{line_no} | {line}\n{pad} | {}{}\n`{}.{key}`: {msg}",
        " ".repeat(col - 1),
        "^".repeat(len.max(1)),
        header.name
    )
}

/// A table header and the lines of its body.
struct Header {
    /// The table's name (`left.motion`, `force`).
    name: String,
    /// The body's lines: (1-based line number, text).
    body: Vec<(usize, String)>,
}

/// The table whose header starts at byte `at` of `text`.
fn header_at(text: &str, at: usize) -> Option<Header> {
    let rest = text.get(at..)?;
    if !rest.starts_with('[') {
        return None;
    }
    let first = rest.lines().next()?;
    let name = first
        .trim()
        .trim_start_matches('[')
        .split(']')
        .next()?
        .trim()
        .to_string();
    let line_of_header = text[..at].matches('\n').count() + 1;
    let body = text
        .lines()
        .enumerate()
        .skip(line_of_header)
        .take_while(|(_, l)| !l.trim_start().starts_with('['))
        .map(|(i, l)| (i + 1, l.to_string()))
        .collect();
    Some(Header { name, body })
}

/// The line of `header`'s body that error message `msg` is about: (line
/// number, line, 1-based column and length of the part to mark, key).
fn find_key(header: &Header, msg: &str) -> Option<(usize, String, usize, usize, String)> {
    let entries = header.body.iter().filter_map(|(n, l)| {
        let (k, v) = l.split_once('=')?;
        let key = k.trim().trim_matches('"').to_string();
        let key_col = l.find(k.trim())? + 1;
        let value = v.split('#').next().unwrap_or("").trim().to_string();
        let value_col = l.len() - v.trim_start().len() + 1;
        Some((*n, l.clone(), key, key_col, value, value_col))
    });
    let entries: Vec<_> = entries.collect();
    if let Some(field) = between(msg, "unknown field `", "`") {
        let (n, l, key, col, ..) = entries.into_iter().find(|e| e.2 == field)?;
        return Some((n, l, col, key.len(), key));
    }
    if let Some(variant) = between(msg, "unknown variant `", "`") {
        let (n, l, key, _, value, col) = entries
            .into_iter()
            .find(|e| e.2 == "kind" && e.4.trim_matches(['"', '\'']) == variant)?;
        return Some((n, l, col, value.len(), key));
    }
    let found = msg.strip_prefix("invalid type: ")?.split(", expected").next()?;
    let (n, l, key, _, value, col) = entries.into_iter().find(|e| same_value(found, &e.4))?;
    Some((n, l, col, value.len(), key))
}

/// Whether TOML value text `value` is what serde describes as `found`
/// (`string "five"`, `integer \`5\``, `floating point \`1.5\``,
/// `boolean \`true\``, `sequence`, `map`).
fn same_value(found: &str, value: &str) -> bool {
    if let Some(s) = found.strip_prefix("string ") {
        let s = s.trim_matches('"');
        return value.len() >= 2 && value[1..value.len() - 1] == *s && value.starts_with(['"', '\'']);
    }
    let literal = between(found, "`", "`");
    if found.starts_with("integer") {
        return literal.and_then(|x| x.parse::<i64>().ok()) == value.replace('_', "").parse::<i64>().ok()
            && value.parse::<i64>().is_ok();
    }
    if found.starts_with("floating point") {
        return match (
            literal.and_then(|x| x.parse::<f64>().ok()),
            value.replace('_', "").parse::<f64>(),
        ) {
            (Some(a), Ok(b)) => a == b && value.parse::<i64>().is_err(),
            _ => false,
        };
    }
    if found.starts_with("boolean") {
        return literal == Some(value);
    }
    if found.starts_with("sequence") {
        return value.starts_with('[');
    }
    if found.starts_with("map") {
        return value.starts_with('{');
    }
    false
}

fn between<'a>(s: &'a str, open: &str, close: &str) -> Option<&'a str> {
    let start = s.find(open)? + open.len();
    let len = s[start..].find(close)?;
    Some(&s[start..start + len])
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;

    fn error(text: &str) -> String {
        Scene::parse(text).unwrap_err().to_string()
    }

    #[test]
    fn errors_inside_kind_tables_name_the_key_on_its_own_line() {
        let e = error("[chain]\nkind = \"monodisperse\"\ngrains = \"five\"\n");
        assert!(e.contains("line 3, column 10"), "{e}");
        assert!(e.contains("`chain.grains`: invalid type: string \"five\""), "{e}");
        let e = error("[chain]\nkind = \"monodisperse\"\ngrains = 5\nfoo = 3\n");
        assert!(
            e.contains("line 4, column 1") && e.contains("`chain.foo`: unknown field `foo`"),
            "{e}"
        );
        let e = error(
            "[chain]\nkind = \"monodisperse\"\ngrains = 5\n[left.motion]\nkind = \"ramp\"\n\
             amplitude_mm = \"x\"\nduration_us = 5.0\n",
        );
        assert!(e.contains("line 6") && e.contains("`left.motion.amplitude_mm`"), "{e}");
        let e = error(
            "[chain]\nkind = \"monodisperse\"\ngrains = 5\n[[force]]\ngrain = 1\nkind = \"step\"\nampl_kn = 0.05\n",
        );
        assert!(
            e.contains("line 7") && e.contains("`force.ampl_kn`: unknown field"),
            "{e}"
        );
        let e = error("[chain]\nkind = \"monodisperse\"\ngrains = 2.5\n");
        assert!(e.contains("line 3") && e.contains("`chain.grains`"), "{e}");
        let e = error("[chain]\nkind = \"monodispers\"\ngrains = 5\n");
        assert!(e.contains("line 2, column 8") && e.contains("unknown variant"), "{e}");
        // Errors the parser already places are left as they are.
        let e = error("[impulse]\nvelocity_mm_per_us = \"x\"\n");
        assert!(e.contains("line 2, column 22") && !e.contains("`impulse."), "{e}");
    }
}
