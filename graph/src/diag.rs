//! Located problems in a graph file, reported all at once.

use std::fmt;

use crate::yaml::Span;

/// One problem: where it is, which node/port/field, what was wrong and what was expected.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Diagnostic {
    pub span: Span,
    /// The node the problem belongs to, with its op when known.
    pub node: Option<(String, Option<String>)>,
    /// `input `x``, `output `y``, `parameter `z``, `field `w``.
    pub item: Option<String>,
    pub message: String,
}

impl Diagnostic {
    pub fn new(span: &Span, message: impl Into<String>) -> Self {
        Diagnostic { span: span.clone(), node: None, item: None, message: message.into() }
    }

    pub fn node(mut self, id: &str, op: Option<&str>) -> Self {
        self.node = Some((id.to_string(), op.map(str::to_string)));
        self
    }

    pub fn item(mut self, item: impl Into<String>) -> Self {
        self.item = Some(item.into());
        self
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "error: {}: ", self.span)?;
        if let Some((id, op)) = &self.node {
            write!(f, "node `{id}`")?;
            if let Some(op) = op {
                write!(f, " ({op})")?;
            }
            if self.item.is_some() {
                write!(f, ", ")?;
            } else {
                write!(f, ": ")?;
            }
        }
        if let Some(item) = &self.item {
            write!(f, "{item}: ")?;
        }
        write!(f, "{}", self.message)
    }
}

/// All problems found in a graph; nothing runs while there is one.
#[derive(Clone, Debug, Default, thiserror::Error)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    pub fn push(&mut self, d: Diagnostic) {
        self.0.push(d);
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn extend(&mut self, other: Diagnostics) {
        self.0.extend(other.0);
    }

    /// `Ok(value)` when no problem was recorded.
    pub fn into_result<T>(mut self, value: T) -> Result<T, Diagnostics> {
        if self.0.is_empty() {
            Ok(value)
        } else {
            self.0.sort();
            self.0.dedup();
            Err(self)
        }
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            writeln!(f, "{d}")?;
        }
        let n = self.0.len();
        write!(f, "{n} problem{}; nothing was run.", if n == 1 { "" } else { "s" })
    }
}

impl From<Diagnostic> for Diagnostics {
    fn from(d: Diagnostic) -> Self {
        Diagnostics(vec![d])
    }
}
