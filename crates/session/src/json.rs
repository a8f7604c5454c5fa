//! A small JSON reader that keeps the line of every value and rejects a key
//! given twice in one object.
//!
//! `serde_json` silently keeps the last of two equal keys and loses where values
//! were, so a station map with `"dorsum"` twice would read without complaint
//! and an error could not name its line. The session files are a few hundred
//! bytes: a direct recursive-descent parser (RFC 8259) is simple and gives
//! every error as `file:line:field`. Writing still goes through `serde_json`.

use crate::error::{Problem, SessionError};
use std::path::Path;

/// Objects and arrays nested deeper than this are refused, so that hostile
/// input cannot exhaust the stack.
const MAX_DEPTH: usize = 64;

/// A parsed value and the line it starts on.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Node {
    pub line: u64,
    pub value: Value,
}

/// A JSON value; objects keep their keys in file order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Value {
    Null,
    Bool(bool),
    Number(f64),
    String(String),
    Array(Vec<Node>),
    Object(Vec<(String, Node)>),
}

impl Value {
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Null => "null",
            Value::Bool(_) => "a boolean",
            Value::Number(_) => "a number",
            Value::String(_) => "a string",
            Value::Array(_) => "an array",
            Value::Object(_) => "an object",
        }
    }
}

struct Parser<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    pos: usize,
    line: u64,
    /// The key path of the value being parsed, for errors.
    field: Vec<String>,
}

/// Joins a key path for messages; the document itself is `(top level)`.
pub(crate) fn field_name(path: &[String]) -> String {
    if path.is_empty() {
        "(top level)".to_owned()
    } else {
        path.join(".")
    }
}

impl Parser<'_> {
    fn error(&self, problem: Problem) -> SessionError {
        SessionError::invalid(self.path, self.line, field_name(&self.field), problem)
    }

    fn syntax(&self, message: impl Into<String>) -> SessionError {
        self.error(Problem::Syntax {
            message: message.into(),
        })
    }

    fn found(&self) -> String {
        match self.bytes.get(self.pos) {
            None => "the end of the file".to_owned(),
            Some(&b) if b.is_ascii_graphic() => format!("'{}'", char::from(b)),
            Some(&b) => format!("byte 0x{b:02x}"),
        }
    }

    fn skip_ws(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            match b {
                b'\n' => self.line += 1,
                b' ' | b'\t' | b'\r' => {}
                _ => return,
            }
            self.pos += 1;
        }
    }

    fn eat(&mut self, byte: u8) -> bool {
        if self.bytes.get(self.pos) == Some(&byte) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, byte: u8, what: &str) -> Result<(), SessionError> {
        if self.eat(byte) {
            Ok(())
        } else {
            Err(self.syntax(format!("expected {what}, found {}", self.found())))
        }
    }

    fn value(&mut self, depth: usize) -> Result<Node, SessionError> {
        self.skip_ws();
        let line = self.line;
        let value = match self.bytes.get(self.pos) {
            Some(b'{') => self.object(depth)?,
            Some(b'[') => self.array(depth)?,
            Some(b'"') => Value::String(self.string()?),
            Some(b't') => self.literal("true", Value::Bool(true))?,
            Some(b'f') => self.literal("false", Value::Bool(false))?,
            Some(b'n') => self.literal("null", Value::Null)?,
            Some(b'-' | b'0'..=b'9') => self.number()?,
            _ => return Err(self.syntax(format!("expected a value, found {}", self.found()))),
        };
        Ok(Node { line, value })
    }

    fn literal(&mut self, word: &str, value: Value) -> Result<Value, SessionError> {
        if self.bytes[self.pos..].starts_with(word.as_bytes()) {
            self.pos += word.len();
            Ok(value)
        } else {
            Err(self.syntax(format!("expected a value, found {}", self.found())))
        }
    }

    fn object(&mut self, depth: usize) -> Result<Value, SessionError> {
        if depth >= MAX_DEPTH {
            return Err(self.syntax(format!("nested deeper than {MAX_DEPTH} levels")));
        }
        self.pos += 1; // '{'
        let mut entries: Vec<(String, Node)> = Vec::new();
        self.skip_ws();
        if self.eat(b'}') {
            return Ok(Value::Object(entries));
        }
        loop {
            self.skip_ws();
            if self.bytes.get(self.pos) != Some(&b'"') {
                return Err(self.syntax(format!("expected a key, found {}", self.found())));
            }
            let key_line = self.line;
            let key = self.string()?;
            self.field.push(key.clone());
            if let Some((_, first)) = entries.iter().find(|(k, _)| *k == key) {
                let first_line = first.line;
                self.line = key_line;
                return Err(self.error(Problem::DuplicateKey { key, first_line }));
            }
            self.skip_ws();
            self.expect(b':', "':'")?;
            let mut node = self.value(depth + 1)?;
            // Errors about a key name the line of the key, where a reader looks.
            node.line = key_line;
            self.field.pop();
            entries.push((key, node));
            self.skip_ws();
            if self.eat(b',') {
                continue;
            }
            self.expect(b'}', "',' or '}'")?;
            return Ok(Value::Object(entries));
        }
    }

    fn array(&mut self, depth: usize) -> Result<Value, SessionError> {
        if depth >= MAX_DEPTH {
            return Err(self.syntax(format!("nested deeper than {MAX_DEPTH} levels")));
        }
        self.pos += 1; // '['
        let mut items = Vec::new();
        self.skip_ws();
        if self.eat(b']') {
            return Ok(Value::Array(items));
        }
        loop {
            self.field.push(format!("[{}]", items.len()));
            items.push(self.value(depth + 1)?);
            self.field.pop();
            self.skip_ws();
            if self.eat(b',') {
                continue;
            }
            self.expect(b']', "',' or ']'")?;
            return Ok(Value::Array(items));
        }
    }

    fn hex4(&mut self) -> Result<u32, SessionError> {
        let digits = self
            .bytes
            .get(self.pos..self.pos + 4)
            .and_then(|d| std::str::from_utf8(d).ok())
            .and_then(|d| {
                u32::from_str_radix(d, 16)
                    .ok()
                    .filter(|_| !d.starts_with('+'))
            });
        let Some(code) = digits else {
            return Err(self.syntax("expected four hex digits after \\u"));
        };
        self.pos += 4;
        Ok(code)
    }

    fn string(&mut self) -> Result<String, SessionError> {
        self.pos += 1; // '"'
        let mut out = String::new();
        loop {
            let start = self.pos;
            while let Some(&b) = self.bytes.get(self.pos) {
                if b == b'"' || b == b'\\' || b < 0x20 {
                    break;
                }
                self.pos += 1;
            }
            // The input is valid UTF-8 and the stops are ASCII, so this slice is too.
            out.push_str(std::str::from_utf8(&self.bytes[start..self.pos]).unwrap_or_default());
            match self.bytes.get(self.pos) {
                Some(b'"') => {
                    self.pos += 1;
                    return Ok(out);
                }
                Some(b'\\') => {
                    self.pos += 1;
                    let Some(&esc) = self.bytes.get(self.pos) else {
                        return Err(self.syntax("unterminated string"));
                    };
                    self.pos += 1;
                    match esc {
                        b'"' => out.push('"'),
                        b'\\' => out.push('\\'),
                        b'/' => out.push('/'),
                        b'b' => out.push('\u{8}'),
                        b'f' => out.push('\u{c}'),
                        b'n' => out.push('\n'),
                        b'r' => out.push('\r'),
                        b't' => out.push('\t'),
                        b'u' => {
                            let hi = self.hex4()?;
                            let code = if (0xD800..0xDC00).contains(&hi) {
                                if !(self.eat(b'\\') && self.eat(b'u')) {
                                    return Err(self.syntax("unpaired surrogate in \\u escape"));
                                }
                                let lo = self.hex4()?;
                                if !(0xDC00..0xE000).contains(&lo) {
                                    return Err(self.syntax("unpaired surrogate in \\u escape"));
                                }
                                0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00)
                            } else {
                                hi
                            };
                            let Some(c) = char::from_u32(code) else {
                                return Err(self.syntax("unpaired surrogate in \\u escape"));
                            };
                            out.push(c);
                        }
                        _ => return Err(self.syntax("unknown escape in string")),
                    }
                }
                Some(_) => return Err(self.syntax("control character in string")),
                None => return Err(self.syntax("unterminated string")),
            }
        }
    }

    fn number(&mut self) -> Result<Value, SessionError> {
        let start = self.pos;
        let digits = |p: &mut Self| {
            let from = p.pos;
            while p.bytes.get(p.pos).is_some_and(u8::is_ascii_digit) {
                p.pos += 1;
            }
            p.pos - from
        };
        self.eat(b'-');
        let int_start = self.pos;
        let int_digits = digits(self);
        let leading_zero = int_digits > 1 && self.bytes[int_start] == b'0';
        let mut ok = int_digits > 0 && !leading_zero;
        if self.eat(b'.') {
            ok &= digits(self) > 0;
        }
        if self.eat(b'e') || self.eat(b'E') {
            if !self.eat(b'+') {
                self.eat(b'-');
            }
            ok &= digits(self) > 0;
        }
        let text = std::str::from_utf8(&self.bytes[start..self.pos]).unwrap_or_default();
        if !ok {
            return Err(self.syntax(format!("{text:?} is not a JSON number")));
        }
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Value::Number(v)),
            _ => Err(self.error(Problem::NotFinite {
                text: text.to_owned(),
            })),
        }
    }
}

/// Parses a whole JSON document.
pub(crate) fn parse(path: &Path, bytes: &[u8]) -> Result<Node, SessionError> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if let Err(e) = std::str::from_utf8(bytes) {
        #[allow(clippy::naive_bytecount)] // once per bad file
        let line = 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64;
        return Err(SessionError::invalid(
            path,
            line,
            "(top level)",
            Problem::NotUtf8,
        ));
    }
    let mut parser = Parser {
        path,
        bytes,
        pos: 0,
        line: 1,
        field: Vec::new(),
    };
    let node = parser.value(0)?;
    parser.skip_ws();
    if parser.pos < bytes.len() {
        return Err(parser.syntax(format!(
            "expected the end of the file, found {}",
            parser.found()
        )));
    }
    Ok(node)
}

/// Typed access to a parsed document, with errors that name the key path.
pub(crate) struct Doc<'a> {
    pub path: &'a Path,
}

impl Doc<'_> {
    pub fn err(&self, line: u64, field: &[&str], problem: Problem) -> SessionError {
        SessionError::invalid(self.path, line, field.join("."), problem)
    }

    /// The entries of an object node.
    pub fn object<'n>(
        &self,
        node: &'n Node,
        field: &[&str],
    ) -> Result<&'n [(String, Node)], SessionError> {
        match &node.value {
            Value::Object(entries) => Ok(entries),
            other => Err(self.wrong(node.line, field, "an object", other)),
        }
    }

    fn wrong(
        &self,
        line: u64,
        field: &[&str],
        expected: &'static str,
        found: &Value,
    ) -> SessionError {
        let field = if field.is_empty() {
            "(top level)".to_owned()
        } else {
            field.join(".")
        };
        SessionError::invalid(
            self.path,
            line,
            field,
            Problem::WrongType {
                expected,
                found: found.kind(),
            },
        )
    }

    /// A required key of an object whose own line is `line`.
    pub fn get<'n>(
        &self,
        entries: &'n [(String, Node)],
        line: u64,
        field: &[&str],
    ) -> Result<&'n Node, SessionError> {
        let key = field.last().copied().unwrap_or_default();
        entries
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, n)| n)
            .ok_or_else(|| self.err(line, field, Problem::MissingKey))
    }

    /// An optional text key of an object: absent or `null` reads as empty; present, it
    /// must be a string.
    pub fn optional_str(
        &self,
        entries: &[(String, Node)],
        field: &[&str],
    ) -> Result<String, SessionError> {
        let key = field.last().copied().unwrap_or_default();
        match entries.iter().find(|(k, _)| k == key) {
            None => Ok(String::new()),
            Some((_, node)) if node.value == Value::Null => Ok(String::new()),
            Some((_, node)) => self.str(node, field).map(str::to_owned),
        }
    }

    pub fn str<'n>(&self, node: &'n Node, field: &[&str]) -> Result<&'n str, SessionError> {
        match &node.value {
            Value::String(s) => Ok(s),
            other => Err(self.wrong(node.line, field, "a string", other)),
        }
    }

    pub fn f64(&self, node: &Node, field: &[&str]) -> Result<f64, SessionError> {
        match &node.value {
            Value::Number(v) => Ok(*v),
            other => Err(self.wrong(node.line, field, "a number", other)),
        }
    }

    pub fn vec3(&self, node: &Node, field: &[&str]) -> Result<[f64; 3], SessionError> {
        let Value::Array(items) = &node.value else {
            return Err(self.wrong(node.line, field, "an array of 3 numbers", &node.value));
        };
        if items.len() != 3 {
            return Err(self.err(
                node.line,
                field,
                Problem::WrongLength {
                    expected: 3,
                    found: items.len(),
                },
            ));
        }
        let mut out = [0.0; 3];
        for (o, item) in out.iter_mut().zip(items) {
            *o = self.f64(item, field)?;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Converts `serde_json`'s value to ours (`serde_json` keeps the last of equal
    /// keys, so the generator below never makes any).
    fn from_serde(v: &serde_json::Value) -> Value {
        match v {
            serde_json::Value::Null => Value::Null,
            serde_json::Value::Bool(b) => Value::Bool(*b),
            serde_json::Value::Number(n) => Value::Number(n.as_f64().unwrap()),
            serde_json::Value::String(s) => Value::String(s.clone()),
            serde_json::Value::Array(a) => Value::Array(
                a.iter()
                    .map(|v| Node {
                        line: 0,
                        value: from_serde(v),
                    })
                    .collect(),
            ),
            serde_json::Value::Object(o) => Value::Object(
                o.iter()
                    .map(|(k, v)| {
                        (
                            k.clone(),
                            Node {
                                line: 0,
                                value: from_serde(v),
                            },
                        )
                    })
                    .collect(),
            ),
        }
    }

    /// Our value without lines, for comparing structure.
    fn strip(v: &Value) -> Value {
        match v {
            Value::Array(a) => Value::Array(
                a.iter()
                    .map(|n| Node {
                        line: 0,
                        value: strip(&n.value),
                    })
                    .collect(),
            ),
            Value::Object(o) => Value::Object(
                o.iter()
                    .map(|(k, n)| {
                        (
                            k.clone(),
                            Node {
                                line: 0,
                                value: strip(&n.value),
                            },
                        )
                    })
                    .collect(),
            ),
            other => other.clone(),
        }
    }

    fn json_value() -> impl Strategy<Value = serde_json::Value> {
        let leaf = prop_oneof![
            Just(serde_json::Value::Null),
            any::<bool>().prop_map(serde_json::Value::Bool),
            any::<i64>().prop_map(|i| serde_json::json!(i)),
            (-1e300..1e300f64).prop_map(|f| serde_json::json!(f)),
            any::<String>().prop_map(serde_json::Value::String),
        ];
        leaf.prop_recursive(4, 32, 6, |inner| {
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..6).prop_map(serde_json::Value::Array),
                proptest::collection::btree_map(any::<String>(), inner, 0..6)
                    .prop_map(|m| serde_json::Value::Object(m.into_iter().collect())),
            ]
        })
    }

    proptest! {
        #[test]
        fn reads_what_serde_json_writes(v in json_value(), pretty in any::<bool>()) {
            let text = if pretty {
                serde_json::to_string_pretty(&v).unwrap()
            } else {
                serde_json::to_string(&v).unwrap()
            };
            let node = parse(Path::new("t.json"), text.as_bytes()).unwrap();
            prop_assert_eq!(strip(&node.value), from_serde(&v));
        }

        #[test]
        fn refuses_what_serde_json_refuses(bytes in proptest::collection::vec(
            prop::sample::select(b" \n{}[]:,\"\\-+.0123456789eEtruefalsn".to_vec()), 0..24)) {
            let ours = parse(Path::new("t.json"), &bytes);
            let theirs = serde_json::from_slice::<serde_json::Value>(&bytes);
            // serde_json accepts duplicate keys, which we refuse on purpose.
            if let Err(SessionError::Invalid { problem: Problem::DuplicateKey { .. }, .. }) = ours {
                prop_assert!(theirs.is_ok());
            } else {
                prop_assert_eq!(ours.is_ok(), theirs.is_ok(), "{:?}", String::from_utf8_lossy(&bytes));
            }
        }
    }

    #[test]
    fn lines_and_key_paths_are_tracked() {
        let text = "{\n  \"a\": {\n    \"b\": [1,\n  2, x]\n  }\n}";
        let err = parse(Path::new("f.json"), text.as_bytes()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.json:4: field a.b.[2]: expected a value, found 'x'"
        );
        let text = "{\"k\": \"\\ud83d\\ude00 \\u00e9\"}";
        let node = parse(Path::new("f.json"), text.as_bytes()).unwrap();
        let Value::Object(o) = node.value else {
            panic!()
        };
        assert_eq!(o[0].1.value, Value::String("😀 é".to_owned()));
    }
}
