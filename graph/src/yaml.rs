//! A span-preserving YAML tree and a serde deserializer over it.
//!
//! Graph files are written by hand, so every value remembers where it came from: validation and
//! parameter errors can then point at `file:line:col` instead of just naming a field. The tree is
//! built from `saphyr-parser` events with YAML 1.2 core-schema scalar resolution.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt::{self, Display, Write as _};
use std::sync::Arc;

use saphyr_parser::{Event, Marker, Parser, ScalarStyle, StrInput, Tag};
use serde::de::{self, DeserializeSeed, Error as _, IntoDeserializer as _, Visitor};

/// Where a YAML value came from. line/col are 1-based, as an editor shows them.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    pub file: Arc<str>,
    pub line: u32,
    pub col: u32,
}

impl Span {
    pub fn new(file: Arc<str>, line: u32, col: u32) -> Span {
        Span { file, line, col }
    }

    /// For values synthesized in code, which have no source location.
    pub fn unknown() -> Span {
        Span::new(Arc::from("<unknown>"), 0, 0)
    }
}

impl Display for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.col)
    }
}

/// A YAML value plus the location of its first token.
#[derive(Clone, Debug)]
pub struct Yaml {
    pub kind: YamlKind,
    pub span: Span,
}

/// Resolved YAML value. Maps keep document order so emitted YAML and error order stay stable.
#[derive(Clone, Debug)]
pub enum YamlKind {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Yaml>),
    Map(Vec<(Key, Yaml)>),
}

/// A mapping key; kept separately from the value so "unknown field" errors can point at the key.
#[derive(Clone, Debug)]
pub struct Key {
    pub name: String,
    pub span: Span,
}

/// YAML parse error with its location.
#[derive(Debug, thiserror::Error)]
#[error("{span}: {message}")]
pub struct ParseError {
    pub span: Span,
    pub message: String,
}

/// Nesting deeper than this is rejected instead of risking a stack overflow in the recursive builder.
const MAX_DEPTH: usize = 256;
/// Bounds the tree size so alias bombs ("billion laughs") fail instead of exhausting memory.
const MAX_NODES: usize = 2_000_000;

fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// Builds a [`Yaml`] tree from parser events.
struct Builder<'a> {
    parser: Parser<'a, StrInput<'a>>,
    file: Arc<str>,
    anchors: HashMap<usize, Yaml>,
    nodes: usize,
}

impl<'a> Builder<'a> {
    /// saphyr markers have 1-based lines but 0-based columns; editors show both 1-based.
    fn span(&self, m: Marker) -> Span {
        Span::new(self.file.clone(), to_u32(m.line()), to_u32(m.col() + 1))
    }

    fn err(&self, span: Span, message: impl Into<String>) -> ParseError {
        ParseError { span, message: message.into() }
    }

    fn next(&mut self) -> Result<(Event<'a>, Span), ParseError> {
        match self.parser.next() {
            Some(Ok((ev, sp))) => Ok((ev, self.span(sp.start))),
            Some(Err(e)) => Err(self.err(self.span(*e.marker()), e.info())),
            None => Err(self.err(Span::new(self.file.clone(), 0, 0), "unexpected end of YAML input")),
        }
    }

    fn document(&mut self) -> Result<Yaml, ParseError> {
        let mut root = None;
        loop {
            match self.next()? {
                (Event::StreamStart | Event::DocumentEnd, _) => {}
                (Event::DocumentStart(_), span) if root.is_some() => {
                    return Err(self.err(span, "multiple YAML documents in one file are not supported"));
                }
                (Event::DocumentStart(_), _) => {
                    let (ev, span) = self.next()?;
                    root = Some(self.node(ev, span, 0)?);
                }
                (Event::StreamEnd, span) => return Ok(root.unwrap_or_else(|| Yaml::new(YamlKind::Null, span))),
                (ev, span) => return Err(self.err(span, format!("unexpected YAML event {ev:?}"))),
            }
        }
    }

    fn count(&mut self, n: usize, span: &Span) -> Result<(), ParseError> {
        self.nodes += n;
        if self.nodes > MAX_NODES {
            return Err(self.err(span.clone(), format!("document expands to more than {MAX_NODES} values")));
        }
        Ok(())
    }

    fn node(&mut self, ev: Event<'a>, span: Span, depth: usize) -> Result<Yaml, ParseError> {
        if depth > MAX_DEPTH {
            return Err(self.err(span, format!("nesting deeper than {MAX_DEPTH} levels")));
        }
        self.count(1, &span)?;
        let (value, anchor) = match ev {
            Event::Scalar(text, style, anchor, tag) => match scalar(text, style, tag.as_deref()) {
                Ok(kind) => (Yaml::new(kind, span), anchor),
                Err(m) => return Err(self.err(span, m)),
            },
            Event::Alias(id) => {
                let Some(target) = self.anchors.get(&id).cloned() else {
                    return Err(self.err(span, "alias refers to an unknown anchor"));
                };
                self.count(size(&target), &span)?;
                return Ok(target);
            }
            Event::SequenceStart(anchor, _) => {
                let mut items = Vec::new();
                loop {
                    match self.next()? {
                        (Event::SequenceEnd, _) => break,
                        (ev, sp) => items.push(self.node(ev, sp, depth + 1)?),
                    }
                }
                (Yaml::new(YamlKind::Seq(items), span), anchor)
            }
            Event::MappingStart(anchor, _) => (self.mapping(span, depth)?, anchor),
            other => return Err(self.err(span, format!("unexpected YAML event {other:?}"))),
        };
        if anchor != 0 {
            self.anchors.insert(anchor, value.clone());
        }
        Ok(value)
    }

    fn mapping(&mut self, span: Span, depth: usize) -> Result<Yaml, ParseError> {
        let mut entries: Vec<(Key, Yaml)> = Vec::new();
        let mut seen: HashMap<String, u32> = HashMap::new();
        loop {
            let key = match self.next()? {
                (Event::MappingEnd, _) => break,
                (Event::Scalar(text, _, anchor, _), sp) => {
                    let key = Key { name: text.into_owned(), span: sp };
                    if anchor != 0 {
                        self.anchors.insert(anchor, Yaml::new(YamlKind::Str(key.name.clone()), key.span.clone()));
                    }
                    key
                }
                (Event::MappingStart(..), sp) => return Err(self.err(sp, "mapping keys must be strings, found a mapping")),
                (Event::SequenceStart(..), sp) => return Err(self.err(sp, "mapping keys must be strings, found a sequence")),
                (_, sp) => return Err(self.err(sp, "mapping keys must be plain strings (aliases are not supported as keys)")),
            };
            if let Some(first) = seen.insert(key.name.clone(), key.span.line) {
                let msg = format!("duplicate key `{}` (first at line {first}, again at line {})", key.name, key.span.line);
                return Err(self.err(key.span, msg));
            }
            let (ev, sp) = self.next()?;
            let value = self.node(ev, sp, depth + 1)?;
            entries.push((key, value));
        }
        Ok(Yaml::new(YamlKind::Map(entries), span))
    }
}

fn size(y: &Yaml) -> usize {
    match &y.kind {
        YamlKind::Seq(items) => 1 + items.iter().map(size).sum::<usize>(),
        YamlKind::Map(entries) => 1 + entries.iter().map(|(_, v)| size(v)).sum::<usize>(),
        _ => 1,
    }
}

/// Resolves a scalar; only plain scalars are typed implicitly, core tags force a type.
fn scalar(text: Cow<'_, str>, style: ScalarStyle, tag: Option<&Tag>) -> Result<YamlKind, String> {
    let core = tag.filter(|t| t.is_yaml_core_schema()).map(|t| t.suffix.as_str());
    let bad = |what: &str| format!("`{text}` is not a valid {what}");
    let kind = match core {
        Some("str") => YamlKind::Str(text.to_string()),
        Some("int") => YamlKind::Int(parse_int(&text).ok_or_else(|| bad("integer"))?),
        Some("float") => YamlKind::Float(parse_float(&text).or_else(|| parse_int(&text).map(|i| i as f64)).ok_or_else(|| bad("float"))?),
        Some("bool") => YamlKind::Bool(parse_bool(&text).ok_or_else(|| bad("boolean"))?),
        Some("null") if is_null(&text) => YamlKind::Null,
        Some("null") => return Err(bad("null")),
        _ if style == ScalarStyle::Plain => resolve_plain(&text),
        _ => YamlKind::Str(text.into_owned()),
    };
    Ok(kind)
}

fn is_null(s: &str) -> bool {
    matches!(s, "" | "~" | "null" | "Null" | "NULL")
}

fn parse_bool(s: &str) -> Option<bool> {
    match s {
        "true" | "True" | "TRUE" => Some(true),
        "false" | "False" | "FALSE" => Some(false),
        _ => None,
    }
}

fn is_digits(s: &str, radix: u32) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_digit(radix))
}

fn is_decimal(s: &str) -> bool {
    is_digits(s.strip_prefix(['-', '+']).unwrap_or(s), 10)
}

/// Core-schema integers without the overflow-to-float fallback (that applies to plain decimals only).
fn parse_int(s: &str) -> Option<i64> {
    if let Some(hex) = s.strip_prefix("0x").filter(|h| is_digits(h, 16)) {
        i64::from_str_radix(hex, 16).ok()
    } else if let Some(oct) = s.strip_prefix("0o").filter(|o| is_digits(o, 8)) {
        i64::from_str_radix(oct, 8).ok()
    } else if is_decimal(s) {
        s.parse().ok()
    } else {
        None
    }
}

/// `[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?` plus the `.inf`/`.nan` spellings.
fn parse_float(s: &str) -> Option<f64> {
    let unsigned = s.strip_prefix(['-', '+']).unwrap_or(s);
    if matches!(unsigned, ".inf" | ".Inf" | ".INF") {
        return Some(if s.starts_with('-') { f64::NEG_INFINITY } else { f64::INFINITY });
    }
    if matches!(s, ".nan" | ".NaN" | ".NAN") {
        return Some(f64::NAN);
    }
    let (mantissa, exp) = match unsigned.find(['e', 'E']) {
        Some(i) => (&unsigned[..i], Some(&unsigned[i + 1..])),
        None => (unsigned, None),
    };
    let mantissa_ok = match mantissa.split_once('.') {
        Some(("", frac)) => is_digits(frac, 10),
        Some((int, frac)) => is_digits(int, 10) && (frac.is_empty() || is_digits(frac, 10)),
        None => is_digits(mantissa, 10),
    };
    (mantissa_ok && exp.is_none_or(is_decimal)).then(|| s.parse().ok()).flatten()
}

fn resolve_plain(s: &str) -> YamlKind {
    if is_null(s) {
        YamlKind::Null
    } else if let Some(b) = parse_bool(s) {
        YamlKind::Bool(b)
    } else if let Some(i) = parse_int(s) {
        YamlKind::Int(i)
    } else if let Some(f) = parse_float(s) {
        YamlKind::Float(f)
    } else {
        YamlKind::Str(s.to_string())
    }
}

impl Yaml {
    /// Parses one YAML document (empty input -> Null). `file` names the source for spans.
    pub fn parse(text: &str, file: &str) -> Result<Yaml, ParseError> {
        let mut b = Builder { parser: Parser::new_from_str(text), file: Arc::from(file), anchors: HashMap::new(), nodes: 0 };
        b.document()
    }

    /// Parses a single value as written on a command line, e.g. `--set a.b=[1, 2]`. Block
    /// collections are refused because `key=a: b` almost always means the string `a: b`.
    pub fn parse_value(text: &str, origin: &str) -> Result<Yaml, ParseError> {
        let value = Yaml::parse(text, origin)?;
        let flow = text.trim_start().starts_with(['[', '{', '&', '!']);
        if matches!(value.kind, YamlKind::Map(_) | YamlKind::Seq(_)) && !flow {
            let message = format!("expected a single value, found a block {}; quote it to pass a string", value.type_name());
            return Err(ParseError { span: value.span, message });
        }
        Ok(value)
    }

    pub fn new(kind: YamlKind, span: Span) -> Yaml {
        Yaml { kind, span }
    }

    pub fn get(&self, key: &str) -> Option<&Yaml> {
        self.as_map()?.iter().find(|(k, _)| k.name == key).map(|(_, v)| v)
    }

    pub fn get_mut(&mut self, key: &str) -> Option<&mut Yaml> {
        let YamlKind::Map(entries) = &mut self.kind else { return None };
        entries.iter_mut().find(|(k, _)| k.name == key).map(|(_, v)| v)
    }

    /// Span of the key itself, for errors about a field's presence rather than its value.
    pub fn key_span(&self, key: &str) -> Option<&Span> {
        self.as_map()?.iter().find(|(k, _)| k.name == key).map(|(k, _)| &k.span)
    }

    /// Inserts or replaces (keeping position when replacing) a map entry. A Null becomes an empty
    /// map first so overrides can create sections (`params:` left empty); other kinds are left alone.
    pub fn insert(&mut self, key: Key, value: Yaml) {
        if matches!(self.kind, YamlKind::Null) {
            self.kind = YamlKind::Map(Vec::new());
        }
        if let YamlKind::Map(entries) = &mut self.kind {
            match entries.iter_mut().find(|(k, _)| k.name == key.name) {
                Some(slot) => *slot = (key, value),
                None => entries.push((key, value)),
            }
        }
    }

    pub fn as_str(&self) -> Option<&str> {
        if let YamlKind::Str(s) = &self.kind { Some(s) } else { None }
    }

    pub fn as_map(&self) -> Option<&[(Key, Yaml)]> {
        if let YamlKind::Map(entries) = &self.kind { Some(entries) } else { None }
    }

    pub fn as_seq(&self) -> Option<&[Yaml]> {
        if let YamlKind::Seq(items) = &self.kind { Some(items) } else { None }
    }

    pub fn as_i64(&self) -> Option<i64> {
        if let YamlKind::Int(i) = self.kind { Some(i) } else { None }
    }

    /// Int or Float, since users write `rate: 5` for float parameters.
    pub fn as_f64(&self) -> Option<f64> {
        match self.kind {
            YamlKind::Int(i) => Some(i as f64),
            YamlKind::Float(f) => Some(f),
            _ => None,
        }
    }

    pub fn type_name(&self) -> &'static str {
        match self.kind {
            YamlKind::Null => "null",
            YamlKind::Bool(_) => "bool",
            YamlKind::Int(_) => "integer",
            YamlKind::Float(_) => "float",
            YamlKind::Str(_) => "string",
            YamlKind::Seq(_) => "sequence",
            YamlKind::Map(_) => "mapping",
        }
    }

    /// Deep merge used by `extends`: maps merge key-wise recursively (other wins), everything else
    /// is replaced by `other`.
    pub fn merge_from(&mut self, other: &Yaml) {
        match (&mut self.kind, &other.kind) {
            (YamlKind::Map(mine), YamlKind::Map(theirs)) => {
                for (k, v) in theirs {
                    match mine.iter_mut().find(|(mk, _)| mk.name == k.name) {
                        Some((_, mv)) => mv.merge_from(v),
                        None => mine.push((k.clone(), v.clone())),
                    }
                }
            }
            _ => *self = other.clone(),
        }
    }

    /// Emits block-style YAML (2-space indent) that [`Yaml::parse`] reads back to an equal tree;
    /// used to write the resolved config of a run next to its results.
    pub fn to_yaml_string(&self) -> String {
        let mut out = String::new();
        match inline(self) {
            Some(s) => {
                out.push_str(&s);
                out.push('\n');
            }
            None => write_block(self, 0, &mut out),
        }
        out
    }

    /// Structural equality ignoring spans (and map order; NaN equals NaN so round trips compare equal).
    pub fn same_value(&self, other: &Yaml) -> bool {
        use YamlKind::*;
        match (&self.kind, &other.kind) {
            (Null, Null) => true,
            (Bool(a), Bool(b)) => a == b,
            (Int(a), Int(b)) => a == b,
            (Float(a), Float(b)) => a == b || (a.is_nan() && b.is_nan()),
            (Str(a), Str(b)) => a == b,
            (Seq(a), Seq(b)) => a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.same_value(y)),
            (Map(a), Map(b)) => a.len() == b.len() && a.iter().all(|(k, v)| other.get(&k.name).is_some_and(|w| v.same_value(w))),
            _ => false,
        }
    }

    /// A short human rendering for error messages, e.g. `3000`, `"abc"`, `[1, 2]`, `{a: 1}`.
    pub fn display_short(&self) -> String {
        const LIMIT: usize = 60;
        let mut out = String::new();
        self.write_flow(&mut out, LIMIT * 4);
        if out.chars().count() > LIMIT {
            out = out.chars().take(LIMIT - 1).chain(['…']).collect();
        }
        out
    }

    /// Flow rendering that stops descending once `budget` bytes are written, so huge values stay cheap.
    fn write_flow(&self, out: &mut String, budget: usize) {
        if out.len() > budget {
            return;
        }
        match &self.kind {
            YamlKind::Str(s) => out.push_str(&quote(s)),
            YamlKind::Seq(items) => {
                out.push('[');
                for (i, item) in items.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    item.write_flow(out, budget);
                }
                out.push(']');
            }
            YamlKind::Map(entries) => {
                out.push('{');
                for (i, (k, v)) in entries.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    out.push_str(&scalar_text(&k.name, true));
                    out.push_str(": ");
                    v.write_flow(out, budget);
                }
                out.push('}');
            }
            _ => out.push_str(&scalar_repr(self)),
        }
    }
}

/// Characters that can appear in a plain scalar without escaping.
fn is_plain_char(c: char) -> bool {
    matches!(c, ' '..='~' | '\u{A0}'..='\u{D7FF}' | '\u{E000}'..='\u{FFFD}' | '\u{10000}'..)
        && !matches!(c, '\u{2028}' | '\u{2029}' | '\u{FEFF}')
}

/// Whether `s` reads back as the same string when written plain (keys are never type-resolved).
fn plain_ok(s: &str, is_key: bool) -> bool {
    let Some(first) = s.chars().next() else { return false };
    (is_key || matches!(resolve_plain(s), YamlKind::Str(_)))
        && !"-?:,[]{}#&*!|>'\"%@` ".contains(first)
        && !s.ends_with(' ')
        && !s.starts_with("...")
        && s.chars().all(|c| is_plain_char(c) && !",[]{}:#".contains(c))
}

fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if is_plain_char(c) => out.push(c),
            c if u32::from(c) <= 0xFFFF => {
                let _ = write!(out, "\\u{:04X}", u32::from(c));
            }
            c => {
                let _ = write!(out, "\\U{:08X}", u32::from(c));
            }
        }
    }
    out.push('"');
    out
}

fn scalar_text(s: &str, is_key: bool) -> Cow<'_, str> {
    if plain_ok(s, is_key) { Cow::Borrowed(s) } else { Cow::Owned(quote(s)) }
}

/// Floats are always written so they re-parse as floats (`1.0`, not `1`).
fn scalar_repr(y: &Yaml) -> String {
    match &y.kind {
        YamlKind::Null => "null".into(),
        YamlKind::Bool(b) => b.to_string(),
        YamlKind::Int(i) => i.to_string(),
        YamlKind::Float(f) if f.is_nan() => ".nan".into(),
        YamlKind::Float(f) if f.is_infinite() => if *f > 0.0 { ".inf" } else { "-.inf" }.into(),
        YamlKind::Float(f) => format!("{f:?}"),
        YamlKind::Str(s) => scalar_text(s, false).into_owned(),
        YamlKind::Seq(_) | YamlKind::Map(_) => String::new(),
    }
}

/// Inline form for scalars, empty collections and sequences of scalars; None for block collections.
fn inline(y: &Yaml) -> Option<String> {
    match &y.kind {
        YamlKind::Map(e) if e.is_empty() => Some("{}".into()),
        YamlKind::Seq(items) if items.iter().all(|i| !matches!(i.kind, YamlKind::Seq(_) | YamlKind::Map(_))) => {
            Some(format!("[{}]", items.iter().map(scalar_repr).collect::<Vec<_>>().join(", ")))
        }
        YamlKind::Map(_) | YamlKind::Seq(_) => None,
        _ => Some(scalar_repr(y)),
    }
}

fn write_block(y: &Yaml, indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    let child = |v: &Yaml, out: &mut String, after_dash: bool| match inline(v) {
        Some(s) => {
            out.push(' ');
            out.push_str(&s);
            out.push('\n');
        }
        None if after_dash => {
            // Put the first line of the nested block right after "- ".
            let mut sub = String::new();
            write_block(v, indent + 2, &mut sub);
            out.push(' ');
            out.push_str(sub.trim_start_matches(' '));
        }
        None => {
            out.push('\n');
            write_block(v, indent + 2, out);
        }
    };
    match &y.kind {
        YamlKind::Map(entries) => {
            for (k, v) in entries {
                let _ = write!(out, "{pad}{}:", scalar_text(&k.name, true));
                child(v, out, false);
            }
        }
        YamlKind::Seq(items) => {
            for item in items {
                let _ = write!(out, "{pad}-");
                child(item, out, true);
            }
        }
        _ => {}
    }
}

/// Error from deserializing a typed struct out of a Yaml tree. `span` is where the problem is;
/// `path` is the dotted field path from the root of the deserialized value (e.g. "rpm_range.1").
#[derive(Debug, Clone)]
pub struct DeError {
    pub message: String,
    pub span: Option<Span>,
    pub path: Vec<String>,
}

impl de::Error for DeError {
    fn custom<T: Display>(msg: T) -> Self {
        DeError { message: msg.to_string(), span: None, path: Vec::new() }
    }
}

impl Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for DeError {}

/// Deserializes T from the tree; errors carry the innermost span and the field path.
pub fn from_yaml<T: de::DeserializeOwned>(value: &Yaml) -> Result<T, DeError> {
    T::deserialize(De(value))
}

/// Gives a span-less error the span of the value being deserialized (innermost wins).
fn with_span<T>(r: Result<T, DeError>, span: &Span) -> Result<T, DeError> {
    r.map_err(|mut e| {
        e.span.get_or_insert_with(|| span.clone());
        e
    })
}

/// Records that an error happened inside child `seg` located at `span`.
fn in_child(mut e: DeError, span: &Span, seg: impl Into<String>) -> DeError {
    e.span.get_or_insert_with(|| span.clone());
    e.path.insert(0, seg.into());
    e
}

struct De<'de>(&'de Yaml);

impl<'de> de::Deserializer<'de> for De<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let y = self.0;
        let r = match &y.kind {
            YamlKind::Null => visitor.visit_unit(),
            YamlKind::Bool(b) => visitor.visit_bool(*b),
            YamlKind::Int(i) => visitor.visit_i64(*i),
            YamlKind::Float(f) => visitor.visit_f64(*f),
            YamlKind::Str(s) => visitor.visit_borrowed_str(s),
            YamlKind::Seq(items) => visit_seq(items, visitor),
            YamlKind::Map(entries) => visitor.visit_map(MapAcc { iter: entries.iter(), pending: None }),
        };
        with_span(r, &y.span)
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.0.kind {
            YamlKind::Null => visitor.visit_none(),
            _ => visitor.visit_some(self),
        }
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.0.kind {
            YamlKind::Null => visitor.visit_unit(),
            _ => with_span(Err(DeError::invalid_type(unexpected(self.0), &"null")), &self.0.span),
        }
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_unit(visitor)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let y = self.0;
        let r = match &y.kind {
            YamlKind::Str(s) => visitor.visit_enum(EnumAcc { name: s, name_span: &y.span, value: None }),
            YamlKind::Map(e) if e.len() == 1 => {
                visitor.visit_enum(EnumAcc { name: &e[0].0.name, name_span: &e[0].0.span, value: Some(&e[0].1) })
            }
            _ => Err(DeError::invalid_type(unexpected(y), &"a variant name or a single-key mapping")),
        };
        with_span(r, &y.span)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_unit()
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf seq tuple tuple_struct map struct identifier
    }
}

/// serde's description of a value, for `invalid type` messages in serde's own wording.
fn unexpected(y: &Yaml) -> de::Unexpected<'_> {
    match &y.kind {
        YamlKind::Null => de::Unexpected::Unit,
        YamlKind::Bool(b) => de::Unexpected::Bool(*b),
        YamlKind::Int(i) => de::Unexpected::Signed(*i),
        YamlKind::Float(f) => de::Unexpected::Float(*f),
        YamlKind::Str(s) => de::Unexpected::Str(s),
        YamlKind::Seq(_) => de::Unexpected::Seq,
        YamlKind::Map(_) => de::Unexpected::Map,
    }
}

/// Visits a sequence and rejects leftovers, which fixed-size targets (`[f64; 2]`) would otherwise ignore.
fn visit_seq<'de, V: Visitor<'de>>(items: &'de [Yaml], visitor: V) -> Result<V::Value, DeError> {
    let mut acc = SeqAcc { iter: items.iter(), index: 0 };
    let value = visitor.visit_seq(&mut acc)?;
    match acc.iter.len() {
        0 => Ok(value),
        _ => Err(DeError::custom(format!("invalid length {}, expected {} elements", items.len(), acc.index))),
    }
}

struct SeqAcc<'de> {
    iter: std::slice::Iter<'de, Yaml>,
    index: usize,
}

impl<'de> de::SeqAccess<'de> for SeqAcc<'de> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, DeError> {
        let Some(item) = self.iter.next() else { return Ok(None) };
        let index = self.index;
        self.index += 1;
        seed.deserialize(De(item)).map(Some).map_err(|e| in_child(e, &item.span, index.to_string()))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.iter.len())
    }
}

struct MapAcc<'de> {
    iter: std::slice::Iter<'de, (Key, Yaml)>,
    pending: Option<&'de (Key, Yaml)>,
}

impl<'de> de::MapAccess<'de> for MapAcc<'de> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, DeError> {
        let Some(entry) = self.iter.next() else { return Ok(None) };
        self.pending = Some(entry);
        let key = &entry.0;
        seed.deserialize(KeyDe(&key.name)).map(Some).map_err(|e| in_child(e, &key.span, key.name.as_str()))
    }

    fn next_value_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<S::Value, DeError> {
        let Some((key, value)) = self.pending.take() else {
            return Err(DeError::custom("map value requested before its key"));
        };
        seed.deserialize(De(value)).map_err(|e| in_child(e, &value.span, key.name.as_str()))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.iter.len())
    }
}

/// Deserializes a mapping key; keys are kept as text, so numeric/bool targets parse it.
struct KeyDe<'de>(&'de str);

macro_rules! key_parse {
    ($($method:ident => $visit:ident as $t:ty),* $(,)?) => {$(
        fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
            match self.0.parse::<$t>() {
                Ok(n) => visitor.$visit(n),
                Err(_) => visitor.visit_borrowed_str(self.0),
            }
        }
    )*};
}

impl<'de> de::Deserializer<'de> for KeyDe<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_borrowed_str(self.0)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_enum(self.0.into_deserializer())
    }

    key_parse! {
        deserialize_i8 => visit_i64 as i64, deserialize_i16 => visit_i64 as i64,
        deserialize_i32 => visit_i64 as i64, deserialize_i64 => visit_i64 as i64,
        deserialize_u8 => visit_u64 as u64, deserialize_u16 => visit_u64 as u64,
        deserialize_u32 => visit_u64 as u64, deserialize_u64 => visit_u64 as u64,
        deserialize_f32 => visit_f64 as f64, deserialize_f64 => visit_f64 as f64,
        deserialize_bool => visit_bool as bool,
    }

    serde::forward_to_deserialize_any! {
        i128 u128 char str string bytes byte_buf option unit unit_struct newtype_struct
        seq tuple tuple_struct map struct identifier ignored_any
    }
}

struct EnumAcc<'de> {
    name: &'de str,
    name_span: &'de Span,
    value: Option<&'de Yaml>,
}

impl<'de> de::EnumAccess<'de> for EnumAcc<'de> {
    type Error = DeError;
    type Variant = Self;

    fn variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<(S::Value, Self), DeError> {
        let v = with_span(seed.deserialize(KeyDe(self.name)), self.name_span)?;
        Ok((v, self))
    }
}

impl<'de> EnumAcc<'de> {
    fn content(&self, expected: &str) -> Result<&'de Yaml, DeError> {
        self.value.ok_or_else(|| DeError::invalid_type(de::Unexpected::UnitVariant, &expected))
    }
}

impl<'de> de::VariantAccess<'de> for EnumAcc<'de> {
    type Error = DeError;

    fn unit_variant(self) -> Result<(), DeError> {
        match self.value {
            None => Ok(()),
            Some(v) if matches!(v.kind, YamlKind::Null) => Ok(()),
            Some(v) => {
                let e = DeError::custom(format!("variant `{}` takes no value, found {}", self.name, v.display_short()));
                Err(in_child(e, &v.span, self.name))
            }
        }
    }

    fn newtype_variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<S::Value, DeError> {
        let v = self.content("newtype variant")?;
        seed.deserialize(De(v)).map_err(|e| in_child(e, &v.span, self.name))
    }

    fn tuple_variant<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value, DeError> {
        let v = self.content("tuple variant")?;
        de::Deserializer::deserialize_tuple(De(v), len, visitor).map_err(|e| in_child(e, &v.span, self.name))
    }

    fn struct_variant<V: Visitor<'de>>(self, fields: &'static [&'static str], visitor: V) -> Result<V::Value, DeError> {
        let v = self.content("struct variant")?;
        de::Deserializer::deserialize_struct(De(v), "", fields, visitor).map_err(|e| in_child(e, &v.span, self.name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    fn parse(text: &str) -> Yaml {
        Yaml::parse(text, "t.yaml").unwrap()
    }

    fn at(s: &Span) -> (u32, u32) {
        (s.line, s.col)
    }

    #[test]
    fn spans_are_editor_positions() {
        let doc = parse("nodes:\n  - id: cam\n    params: { rpm: 3000 }\n");
        assert_eq!(at(&doc.span), (1, 1));
        assert_eq!(at(doc.key_span("nodes").unwrap()), (1, 1));
        let nodes = doc.get("nodes").unwrap();
        assert_eq!(at(&nodes.span), (2, 3));
        let item = &nodes.as_seq().unwrap()[0];
        assert_eq!(at(&item.span), (2, 5));
        assert_eq!(at(item.key_span("id").unwrap()), (2, 5));
        assert_eq!(at(&item.get("id").unwrap().span), (2, 9));
        let params = item.get("params").unwrap();
        assert_eq!(at(&params.span), (3, 13));
        assert_eq!(at(params.key_span("rpm").unwrap()), (3, 15));
        assert_eq!(at(&params.get("rpm").unwrap().span), (3, 20));
        assert_eq!(params.get("rpm").unwrap().span.to_string(), "t.yaml:3:20");
    }

    #[test]
    fn scalar_resolution() {
        let doc = parse(
            "a: [null, Null, ~, '', true, FALSE, 12, -3, +4, 0x1f, 0o17, 99999999999999999999, 1.5, .5, 1., 1e3, -.inf, .NaN, abc, '12', \"true\", 1_000]\nb:\nc: |\n  7\n",
        );
        let kinds: Vec<String> = doc.get("a").unwrap().as_seq().unwrap().iter().map(|v| format!("{:?}", v.kind)).collect();
        let want = [
            "Null",
            "Null",
            "Null",
            "Str(\"\")",
            "Bool(true)",
            "Bool(false)",
            "Int(12)",
            "Int(-3)",
            "Int(4)",
            "Int(31)",
            "Int(15)",
            "Float(1e20)",
            "Float(1.5)",
            "Float(0.5)",
            "Float(1.0)",
            "Float(1000.0)",
            "Float(-inf)",
            "Float(NaN)",
            "Str(\"abc\")",
            "Str(\"12\")",
            "Str(\"true\")",
            "Str(\"1_000\")",
        ];
        assert_eq!(kinds, want);
        assert!(matches!(doc.get("b").unwrap().kind, YamlKind::Null));
        assert_eq!(doc.get("c").unwrap().as_str(), Some("7\n"));
        assert!(matches!(parse("").kind, YamlKind::Null));
        assert!(matches!(parse("# only a comment\n").kind, YamlKind::Null));
    }

    #[test]
    fn tags_and_anchors() {
        let doc = parse("a: !!str 12\nb: !!float 3\nc: !!int '7'\nd: !custom x\nbase: &b {x: 1, y: [2]}\ncopy: *b\n");
        assert_eq!(doc.get("a").unwrap().as_str(), Some("12"));
        assert!(matches!(doc.get("b").unwrap().kind, YamlKind::Float(f) if f == 3.0));
        assert_eq!(doc.get("c").unwrap().as_i64(), Some(7));
        assert_eq!(doc.get("d").unwrap().as_str(), Some("x"));
        let copy = doc.get("copy").unwrap();
        assert!(copy.same_value(doc.get("base").unwrap()));
        assert_eq!(at(&copy.span), (5, 10));
        let err = Yaml::parse("a: !!int abc\n", "t.yaml").unwrap_err();
        assert_eq!(err.to_string(), "t.yaml:1:10: `abc` is not a valid integer");
    }

    #[test]
    fn structural_errors() {
        let err = Yaml::parse("a: 1\nb: 2\na: 3\n", "t.yaml").unwrap_err();
        assert_eq!(at(&err.span), (3, 1));
        assert!(err.message.contains("`a`") && err.message.contains("line 1") && err.message.contains("line 3"), "{err}");
        let err = Yaml::parse("? [1, 2]\n: x\n", "t.yaml").unwrap_err();
        assert!(err.message.contains("keys must be strings"), "{err}");
        let err = Yaml::parse("a: 1\n---\nb: 2\n", "t.yaml").unwrap_err();
        assert!(err.message.contains("multiple"), "{err}");
        assert_eq!(at(&err.span), (2, 1));
        let err = Yaml::parse("a: [1, 2\n", "t.yaml").unwrap_err();
        assert_eq!(&*err.span.file, "t.yaml");
        let bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\nc: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\ne: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\ng: [*f, *f, *f, *f, *f, *f, *f, *f, *f, *f]\n";
        assert!(Yaml::parse(bomb, "t.yaml").is_err());
        assert!(Yaml::parse(&"[".repeat(1000), "t.yaml").is_err());
    }

    #[test]
    fn parse_value_for_command_line() {
        let v = Yaml::parse_value("[1, 2]", "--set").unwrap();
        assert_eq!(v.display_short(), "[1, 2]");
        assert_eq!(v.span.to_string(), "--set:1:1");
        assert_eq!(Yaml::parse_value("3000", "--set").unwrap().as_i64(), Some(3000));
        assert_eq!(Yaml::parse_value("{a: 1}", "--set").unwrap().display_short(), "{a: 1}");
        assert_eq!(Yaml::parse_value("hello world", "--set").unwrap().as_str(), Some("hello world"));
        assert!(matches!(Yaml::parse_value("", "--set").unwrap().kind, YamlKind::Null));
        assert!(Yaml::parse_value("a: b", "--set").is_err());
        assert!(Yaml::parse_value("[1, 2", "--set").is_err());
    }

    #[test]
    fn insert_get_merge() {
        let mut doc = parse("a: 1\nb: {x: 1, y: 2}\nc: [1]\n");
        doc.merge_from(&parse("b: {y: 3, z: 4}\nc: [2, 3]\nd: new\n"));
        assert!(doc.same_value(&parse("a: 1\nb: {x: 1, y: 3, z: 4}\nc: [2, 3]\nd: new\n")));
        doc.insert(Key { name: "a".into(), span: Span::unknown() }, Yaml::new(YamlKind::Bool(true), Span::unknown()));
        assert_eq!(doc.as_map().unwrap()[0].0.name, "a");
        assert!(matches!(doc.get("a").unwrap().kind, YamlKind::Bool(true)));
        *doc.get_mut("d").unwrap() = Yaml::new(YamlKind::Float(2.0), Span::unknown());
        assert_eq!(doc.get("d").unwrap().as_f64(), Some(2.0));
        assert_eq!(doc.get("a").unwrap().as_f64(), None);
        let mut null = Yaml::new(YamlKind::Null, Span::unknown());
        null.insert(Key { name: "k".into(), span: Span::unknown() }, Yaml::new(YamlKind::Int(1), Span::unknown()));
        assert_eq!(null.get("k").unwrap().as_f64(), Some(1.0));
        assert_eq!(null.type_name(), "mapping");
        assert!(parse("[1]").get("k").is_none());
    }

    #[test]
    fn display_short_renders_and_truncates() {
        assert_eq!(parse("3000").display_short(), "3000");
        assert_eq!(parse("abc").display_short(), "\"abc\"");
        assert_eq!(parse("{a: 1, 'b c': [x, 2.5, null]}").display_short(), "{a: 1, b c: [\"x\", 2.5, null]}");
        let long = parse(&format!("[{}]", vec!["12345"; 100].join(", "))).display_short();
        assert_eq!(long.chars().count(), 60);
        assert!(long.ends_with('…'));
    }

    #[test]
    fn round_trip() {
        let text = r##"
name: "true"
num_str: '123'
empty: ''
colon: "a: b"
hash: "#x"
dash: "- y"
quotes: "he said \"hi\" and 'yo'"
multi: "line1\nline2\n"
tabbed: "a\tb \\ c"
unicode: "héllo ✓ \u2028 \u0007"
spaces: " padded "
dots: "..."
tilde: "~"
floats: [1.0, 1e-7, .inf, -.inf, .nan, -0.0, 1e300]
ints: [0, -5, 9223372036854775807]
bools: [true, false]
nothing: null
em: {}
es: []
"key with: colon": 1
"123": numeric key
nested:
  - id: cam
    params: {rpm: 3000, list: [a, "b,c", "[x]"]}
  - [[1, 2], {}, [], {a: [], b: {c: d}}]
  - - x
    - {y: 1}
"##;
        let doc = parse(text);
        let out = doc.to_yaml_string();
        let back = Yaml::parse(&out, "out.yaml").unwrap_or_else(|e| panic!("{e}\n{out}"));
        assert!(doc.same_value(&back), "{out}");
        assert_eq!(back.to_yaml_string(), out);
        assert!(out.contains("floats: [1.0, 1e-7, .inf, -.inf, .nan, -0.0, 1e300]\n"), "{out}");
        assert!(out.contains("em: {}\nes: []\n"), "{out}");
        assert!(out.contains("  - id: cam\n    params:\n      rpm: 3000\n"), "{out}");
        for scalar in ["x", "\"\"", "1.0", "[]"] {
            assert!(parse(&parse(scalar).to_yaml_string()).same_value(&parse(scalar)));
        }
        assert!(!parse("a: 1").same_value(&parse("a: 1.0")));
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        Fast,
        Slow,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct P {
        rpm: f64,
        #[serde(default)]
        blades: u32,
        range: Option<[f64; 2]>,
        mode: Mode,
    }

    fn de(text: &str) -> Result<P, DeError> {
        from_yaml(&parse(text))
    }

    #[test]
    fn deserialize_ok() {
        let p = de("rpm: 3000\nrange: [1, 2.5]\nmode: fast\n").unwrap();
        assert_eq!((p.rpm, p.blades, p.range, p.mode), (3000.0, 0, Some([1.0, 2.5]), Mode::Fast));
        let p = de("rpm: 1.5\nblades: 4\nrange: null\nmode: slow\n").unwrap();
        assert_eq!((p.blades, p.range), (4, None));
    }

    #[test]
    fn deserialize_errors_point_at_the_problem() {
        let e = de("rpm: 1\nblade: 3\nmode: fast\n").unwrap_err();
        assert!(e.message.contains("`blade`") && e.message.contains("`blades`"), "{e}");
        assert_eq!(at(e.span.as_ref().unwrap()), (2, 1));
        assert_eq!(e.path, ["blade"]);

        let e = de("mode: fast\nrpm: \"abc\"\n").unwrap_err();
        assert_eq!(at(e.span.as_ref().unwrap()), (2, 6));
        assert_eq!(e.path, ["rpm"]);

        let e = de("rpm: 1\nmode: fast\nrange: [1, x]\n").unwrap_err();
        assert_eq!(e.path, ["range", "1"]);
        assert_eq!(at(e.span.as_ref().unwrap()), (3, 12));

        let e = de("rpm: 1\nmode: fast\nrange: [1, 2, 3]\n").unwrap_err();
        assert_eq!(e.path, ["range"]);

        let e = de("x:\n  blades: 2\n  mode: fast\n");
        assert!(e.is_err());
        let e = from_yaml::<P>(parse("x:\n  blades: 2\n  mode: fast\n").get("x").unwrap()).unwrap_err();
        assert!(e.message.contains("missing field `rpm`"), "{e}");
        assert_eq!(at(e.span.as_ref().unwrap()), (2, 3));
        assert!(e.path.is_empty());

        let e = de("rpm: 1\nblades: 2.5\nmode: fast\n").unwrap_err();
        assert_eq!(e.message, "invalid type: floating point `2.5`, expected u32");
        assert_eq!(e.path, ["blades"]);

        let e = de("rpm: 1\nmode: medium\n").unwrap_err();
        assert!(e.message.contains("`medium`") && e.message.contains("`fast`") && e.message.contains("`slow`"), "{e}");
        assert_eq!((e.path.clone(), at(e.span.as_ref().unwrap())), (vec!["mode".to_string()], (2, 7)));

        let e = de("rpm: 1\nmode: [fast]\n").unwrap_err();
        assert_eq!(e.path, ["mode"]);
        assert!(from_yaml::<P>(&parse("[1]")).unwrap_err().span.is_some());
    }

    #[derive(Debug, Deserialize, PartialEq)]
    enum Shape {
        Unit,
        Circle(f64),
        Rect { w: u32, h: u32 },
        Pair(i32, i32),
    }

    #[derive(Debug, Deserialize, PartialEq)]
    struct Wrap(u8);

    #[test]
    fn deserialize_enums_maps_and_newtypes() {
        let shapes: Vec<Shape> = from_yaml(&parse("[Unit, {Circle: 2}, {Rect: {w: 1, h: 2}}, {Pair: [3, -4]}, {Unit: null}]")).unwrap();
        assert_eq!(shapes, [Shape::Unit, Shape::Circle(2.0), Shape::Rect { w: 1, h: 2 }, Shape::Pair(3, -4), Shape::Unit]);
        let e = from_yaml::<Vec<Shape>>(&parse("- Unit\n- Rect: {w: 1, h: -2}\n")).unwrap_err();
        assert_eq!(e.path, ["1", "Rect", "h"]);
        assert_eq!(at(e.span.as_ref().unwrap()), (2, 19));
        let m: std::collections::BTreeMap<u32, Wrap> = from_yaml(&parse("1: 5\n20: 6\n")).unwrap();
        assert_eq!(m.into_iter().collect::<Vec<_>>(), [(1, Wrap(5)), (20, Wrap(6))]);
        let e = from_yaml::<std::collections::BTreeMap<u32, u8>>(&parse("a: 1\n")).unwrap_err();
        assert_eq!((e.path.clone(), at(e.span.as_ref().unwrap())), (vec!["a".to_string()], (1, 1)));
        assert!(from_yaml::<()>(&parse("~")).is_ok());
        assert!(from_yaml::<()>(&parse("1")).unwrap_err().span.is_some());
    }
}
