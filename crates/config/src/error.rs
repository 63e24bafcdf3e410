//! Configuration errors: where (`file:line:column`, or the TOML path when no span is known)
//! and what (the field, the value, what is allowed).

use std::fmt;
use std::ops::Range;

/// The class of a configuration error.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file could not be read.
    Io,
    /// No such file, and no embedded system of that name.
    NotFound,
    /// Not valid TOML.
    Syntax,
    /// A key the schema does not have (the message suggests the nearest one).
    UnknownField,
    /// A value of the wrong TOML type, a missing key, an unknown variant.
    Schema,
    /// A quantity whose unit is missing, unknown or of the wrong dimension.
    Unit,
    /// A reference to a node, passage, flow law, valve type or chamber that does not exist.
    UnknownName,
    /// A value outside what the model allows (negative volume, `b ≥ 1`, `p_low ≥ p_high`, …).
    Invalid,
    /// The resolved network fails [`airloop_model::Network::validate`].
    Network,
    /// The controller cannot be built from the layout, thresholds or phases.
    Controller,
}

/// An error in a system file.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    pub kind: ErrorKind,
    /// The file's label (its path, or `embedded:NAME`).
    pub file: String,
    /// 1-based line and column of the offending key or value, when known.
    pub line: Option<usize>,
    pub column: Option<usize>,
    /// TOML path of the offending item, e.g. `passage[3].law`, when known.
    pub path: Option<String>,
    pub message: String,
}

impl fmt::Display for ConfigError {
    /// `file:line:column: message`, or `file: path: message` when no position is known.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column, &self.path) {
            (Some(l), Some(c), Some(p)) => write!(f, "{}:{l}:{c}: {p}: {}", self.file, self.message),
            (Some(l), Some(c), None) => write!(f, "{}:{l}:{c}: {}", self.file, self.message),
            (_, _, Some(p)) => write!(f, "{}: {p}: {}", self.file, self.message),
            _ => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for ConfigError {}

/// Where an error points: a byte span into the text and/or a TOML path.
#[derive(Clone, Debug, Default)]
pub(crate) struct At {
    pub span: Option<Range<usize>>,
    pub path: Option<String>,
}

impl At {
    pub fn span(span: Range<usize>, path: impl Into<String>) -> Self {
        At {
            span: Some(span),
            path: Some(path.into()),
        }
    }
    pub fn path(path: impl Into<String>) -> Self {
        At {
            span: None,
            path: Some(path.into()),
        }
    }
}

/// Turns an error with a byte span into one with line and column for `text`.
pub(crate) struct Source<'a> {
    pub text: &'a str,
    pub file: &'a str,
}

impl Source<'_> {
    pub fn error(&self, kind: ErrorKind, at: At, message: impl Into<String>) -> ConfigError {
        let (line, column) = match at.span {
            Some(s) => {
                let (l, c) = line_column(self.text, s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ConfigError {
            kind,
            file: self.file.to_string(),
            line,
            column,
            path: at.path,
            message: message.into(),
        }
    }

    /// A `toml` parse or schema error, with the unknown-field message improved.
    pub fn toml_error(&self, e: &toml::de::Error) -> ConfigError {
        let raw = e.message().trim().to_string();
        let (kind, mut message) = improve_message(&raw);
        if message.is_empty() {
            message = self.missing_value(e.span());
        }
        self.error(
            kind,
            At {
                span: e.span(),
                path: None,
            },
            message,
        )
    }
}

impl Source<'_> {
    /// What the TOML parser left unsaid (it gives no message for a file cut after `key = `):
    /// a value is missing, and which key it belongs to.
    fn missing_value(&self, span: Option<Range<usize>>) -> String {
        let at = span.map_or(self.text.len(), |s| s.start).min(self.text.len());
        let mut at_b = at;
        while !self.text.is_char_boundary(at_b) {
            at_b -= 1;
        }
        let line_start = self.text[..at_b].rfind('\n').map_or(0, |i| i + 1);
        let before = self.text[line_start..at_b].trim_end();
        let key = before.strip_suffix('=').map(str::trim).filter(|k| !k.is_empty());
        let rest_of_file_blank = self.text[at_b..].trim().is_empty();
        let what = match key {
            Some(k) => format!("a value for `{k}` is missing"),
            None => "the TOML is incomplete".to_string(),
        };
        if rest_of_file_blank {
            format!(
                "{what}: the file ends here (was it cut short?); expected a value such as \"text\", a number, [a, list] or {{ a = table }}"
            )
        } else {
            format!("{what}: expected a value such as \"text\", a number, [a, list] or {{ a = table }}")
        }
    }
}

/// 1-based line and column (in characters) of byte offset `at`.
pub fn line_column(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let mut at = at;
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Levenshtein distance, for "did you mean" suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The candidate nearest to `word`, if it is near enough to be a plausible typo.
pub fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let best = candidates
        .into_iter()
        .map(|c| (edit_distance(&word.to_lowercase(), &c.to_lowercase()), c))
        .min_by_key(|(d, _)| *d)?;
    let limit = (word.chars().count().max(best.1.chars().count()) / 2).max(1);
    (best.0 <= limit).then_some(best.1)
}

/// `", did you mean `x`?"` or `""`.
pub fn suggestion<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    nearest(word, candidates).map_or_else(String::new, |s| format!(", did you mean `{s}`?"))
}

/// The backquoted names in a serde message, e.g. from "expected one of `a`, `b`".
fn backquoted(s: &str) -> Vec<&str> {
    s.split('`').skip(1).step_by(2).collect()
}

/// Classifies a `toml` message and rewrites serde's unknown-field and unknown-variant
/// messages into "unknown field `p_hihg`, did you mean `p_high`? (expected one of …)".
fn improve_message(raw: &str) -> (ErrorKind, String) {
    for (prefix, what) in [("unknown field", "field"), ("unknown variant", "value")] {
        if let Some(rest) = raw.strip_prefix(prefix) {
            let names = backquoted(rest);
            if let Some((&given, expected)) = names.split_first() {
                let mut msg = format!("unknown {what} `{given}`");
                msg += &suggestion(given, expected.iter().copied());
                if expected.is_empty() {
                    msg += " (this table takes no keys)";
                } else {
                    let list: Vec<String> = expected.iter().map(|e| format!("`{e}`")).collect();
                    msg += &format!(" (expected one of {})", list.join(", "));
                }
                let kind = if what == "field" {
                    ErrorKind::UnknownField
                } else {
                    ErrorKind::Schema
                };
                return (kind, msg);
            }
        }
    }
    let schema_words = [
        "missing field",
        "invalid type",
        "duplicate field",
        "invalid value",
        "invalid length",
        "expected",
        "wanted",
    ];
    let kind = if schema_words.iter().any(|w| raw.starts_with(w)) {
        ErrorKind::Schema
    } else {
        ErrorKind::Syntax
    };
    (kind, raw.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based_and_count_characters() {
        let t = "a = 1\nbé = \"x\"\n";
        assert_eq!(line_column(t, 0), (1, 1));
        assert_eq!(line_column(t, 6), (2, 1));
        let at = t.find("\"x\"").unwrap();
        assert_eq!(line_column(t, at), (2, 6));
    }

    #[test]
    fn nearest_field_is_suggested_for_a_typo_only() {
        assert_eq!(nearest("p_hihg", ["p_low", "p_high", "dp"]), Some("p_high"));
        assert_eq!(nearest("zzzzzzzz", ["p_low", "p_high"]), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }

    #[test]
    fn serde_unknown_field_message_gets_a_suggestion() {
        let (k, m) = improve_message("unknown field `p_hihg`, expected one of `mechanism`, `p_high`, `p_low`");
        assert_eq!(k, ErrorKind::UnknownField);
        assert!(m.starts_with("unknown field `p_hihg`, did you mean `p_high`?"), "{m}");
    }
}
