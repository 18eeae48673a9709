//! Operators as the graph sees them: declarations (ports, params schema, doc) and the
//! `params -> check() -> build` path that turns YAML into a running operator.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use eventpro_params::Ranged;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::message::{Message, PortType};
use crate::yaml::{Span, Yaml, from_yaml};

/// Explicit roles, as in copper-rs: sources have no inputs, sinks no outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Source,
    Transform,
    Sink,
}

#[derive(Clone, Copy, Debug)]
pub struct PortSpec {
    pub name: &'static str,
    pub ty: PortType,
    pub doc: &'static str,
    /// Inputs only: may stay unconnected.
    pub optional: bool,
}

impl PortSpec {
    pub const fn new(name: &'static str, ty: PortType, doc: &'static str) -> PortSpec {
        PortSpec { name, ty, doc, optional: false }
    }

    pub const fn optional(name: &'static str, ty: PortType, doc: &'static str) -> PortSpec {
        PortSpec { name, ty, doc, optional: true }
    }
}

/// An operator declaration the registry reads.
pub struct OpSpec {
    pub name: &'static str,
    pub role: Role,
    /// One paragraph: what it does, with the paper section it implements.
    pub doc: &'static str,
    pub inputs: &'static [PortSpec],
    pub outputs: &'static [PortSpec],
    /// JSON Schema of the params (for `eventpro ops`, docs and editor completion).
    pub params_schema: fn() -> serde_json::Value,
    /// Parses and checks params; the result can build the operator.
    pub prepare: fn(&Yaml, &PrepareContext) -> Result<Prepared, Vec<ParamProblem>>,
}

impl OpSpec {
    pub fn input(&self, name: &str) -> Option<(usize, &PortSpec)> {
        self.inputs.iter().enumerate().find(|(_, p)| p.name == name)
    }

    pub fn output(&self, name: &str) -> Option<(usize, &PortSpec)> {
        self.outputs.iter().enumerate().find(|(_, p)| p.name == name)
    }

    /// Names of the params, from the schema (following a top-level `$ref`).
    pub fn param_names(&self) -> Vec<String> {
        let schema = (self.params_schema)();
        let root = match schema.get("$ref").and_then(|r| r.as_str()).and_then(|r| r.strip_prefix("#/$defs/")) {
            Some(name) => &schema["$defs"][name],
            None => &schema,
        };
        root["properties"].as_object().map(|m| m.keys().cloned().collect()).unwrap_or_default()
    }
}

/// All operators known to a program.
pub struct Registry {
    pub ops: Vec<OpSpec>,
}

impl Registry {
    pub fn get(&self, name: &str) -> Option<&OpSpec> {
        self.ops.iter().find(|o| o.name == name)
    }

    pub fn names(&self) -> Vec<&'static str> {
        let mut v: Vec<_> = self.ops.iter().map(|o| o.name).collect();
        v.sort_unstable();
        v
    }
}

/// What `check()` may consult: where relative paths are resolved from.
#[derive(Clone, Debug)]
pub struct PrepareContext {
    /// The graph file's folder.
    pub base_dir: PathBuf,
    /// The node's params as written, with their origins.
    pub params: Yaml,
}

impl PrepareContext {
    /// Resolves a path param relative to the file the value was written in (a base graph, an
    /// ablation extending it), or to the working directory for `--set` values.
    pub fn resolve(&self, field: &str, path: &std::path::Path) -> PathBuf {
        if path.is_absolute() {
            return path.to_path_buf();
        }
        let mut value = Some(&self.params);
        for part in field.split('.') {
            value = value.and_then(|v| v.get(part));
        }
        let origin = value.map(|v| v.span.file.to_string());
        match origin {
            Some(f) if f.starts_with("--set") => path.to_path_buf(),
            Some(f) if std::path::Path::new(&f).is_file() => {
                std::path::Path::new(&f).parent().map_or_else(|| path.to_path_buf(), |dir| dir.join(path))
            }
            _ => self.base_dir.join(path),
        }
    }
}

/// A params problem: which field (dotted path) and why. The graph validator adds the location.
#[derive(Clone, Debug)]
pub struct ParamProblem {
    pub field: Option<String>,
    pub span: Option<Span>,
    pub message: String,
}

impl ParamProblem {
    pub fn field(field: &str, message: impl Into<String>) -> Self {
        ParamProblem { field: Some(field.to_string()), span: None, message: message.into() }
    }
}

impl From<eventpro_params::RangeProblem> for ParamProblem {
    fn from(p: eventpro_params::RangeProblem) -> Self {
        ParamProblem { field: Some(p.field), span: None, message: p.message }
    }
}

/// Builds an operator from its checked params, once.
pub type BuildFn = Box<dyn FnOnce(&BuildContext) -> Result<Box<dyn Operator>, OpError> + Send>;

/// Checked params ready to build an operator, with their resolved (defaults filled) values.
pub struct Prepared {
    pub resolved: serde_json::Value,
    pub build: BuildFn,
}

/// What an operator gets at construction: who it is, its seed, and (sinks only) where to write.
#[derive(Clone, Debug)]
pub struct BuildContext {
    pub node: String,
    pub graph_name: String,
    pub trial: String,
    /// Seed for this node, derived from the run seed and the node id.
    pub seed: u64,
    /// The trial's run directory; only sinks write there.
    pub run_dir: PathBuf,
    /// Sources stop after this much sensor time (from their first event).
    pub duration_limit_us: Option<i64>,
}

/// Linfa-style checked hyper-parameters: typed, defaulted, `deny_unknown_fields`, then checked.
/// Declared with `#[eventpro_params::params]`: each field's default, doc and range on the field;
/// [`prepare`] reports the declared ranges ([`eventpro_params::Ranged`]) before and beside what
/// `check` finds (the relations between fields, the conversion into the kernel's types).
pub trait Params: DeserializeOwned + Serialize + schemars::JsonSchema + eventpro_params::Ranged + Sized {
    type Checked: Send + 'static;
    fn check(self, ctx: &PrepareContext) -> Result<Self::Checked, Vec<ParamProblem>>;

    /// The params as recorded in `graph.resolved.yaml`: by default as given (with defaults);
    /// path params make themselves absolute so the record stands on its own.
    fn recorded(&self, _ctx: &PrepareContext) -> Self
    where
        Self: Clone,
    {
        self.clone()
    }
}

/// The params of an operator that takes none (an empty mapping, or none at all).
#[eventpro_params::params]
#[derive(Clone, Debug, Default, serde::Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

impl Params for NoParams {
    type Checked = ();

    fn check(self, _ctx: &PrepareContext) -> Result<(), Vec<ParamProblem>> {
        Ok(())
    }
}

/// An operator type: its params and how to build it from checked params.
pub trait OperatorFactory {
    type Params: Params;
    fn build(params: <Self::Params as Params>::Checked, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError>;
}

/// `OpSpec::prepare` for a factory.
pub fn prepare<F: OperatorFactory + 'static>(yaml: &Yaml, ctx: &PrepareContext) -> Result<Prepared, Vec<ParamProblem>>
where
    F::Params: Clone,
{
    let params: F::Params = from_yaml(yaml)
        .map_err(|e| vec![ParamProblem { field: (!e.path.is_empty()).then(|| e.path.join(".")), span: e.span, message: e.message }])?;
    let resolved = serde_json::to_value(params.recorded(ctx)).unwrap_or(serde_json::Value::Null);
    let mut problems: Vec<ParamProblem> = params.out_of_range().into_iter().map(ParamProblem::from).collect();
    let checked = match params.check(ctx) {
        Ok(c) if problems.is_empty() => c,
        Ok(_) => return Err(problems),
        Err(more) => {
            problems.extend(more);
            return Err(problems);
        }
    };
    Ok(Prepared { resolved, build: Box::new(move |bctx: &BuildContext| F::build(checked, bctx)) })
}

/// `OpSpec::params_schema` for a params type.
pub fn schema<P: schemars::JsonSchema>() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(P)).unwrap_or(serde_json::Value::Null)
}

/// An operator failure; the runtime adds the node.
#[derive(Debug, thiserror::Error)]
pub enum OpError {
    #[error(transparent)]
    Read(#[from] eventpro_events::ReadError),
    #[error(transparent)]
    Table(#[from] crate::table::TableError),
    #[error("rows: {0}")]
    Column(#[from] crate::table::ColumnError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("{0}")]
    Other(String),
}

impl OpError {
    pub fn msg(m: impl Into<String>) -> Self {
        OpError::Other(m.into())
    }
}

/// Where an operator puts its output messages during a call.
pub struct Outputs {
    pub(crate) pending: Vec<(usize, Message)>,
    pub(crate) aborted: Arc<AtomicBool>,
    /// Problems that do not stop the run; they go into the trial's provenance.
    pub(crate) warnings: Vec<String>,
}

impl Outputs {
    pub fn new(aborted: Arc<AtomicBool>) -> Self {
        Outputs { pending: Vec::new(), aborted, warnings: Vec::new() }
    }

    /// Records a problem that does not stop the run (e.g. a simulated drone that cannot
    /// follow its reference): the runtime writes it into `provenance.json` under `warnings`.
    pub fn warn(&mut self, message: impl Into<String>) {
        self.warnings.push(message.into());
    }

    /// Sends `msg` on output port `port` (index into the op's `outputs`).
    pub fn emit(&mut self, port: usize, msg: Message) {
        self.pending.push((port, msg));
    }

    /// True when another node failed: sinks still flush but mark their output incomplete.
    pub fn run_aborted(&self) -> bool {
        self.aborted.load(Ordering::Relaxed)
    }

    pub fn take(&mut self) -> Vec<(usize, Message)> {
        std::mem::take(&mut self.pending)
    }
}

/// How a node with several inputs takes their messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FanIn {
    /// In sensor-time order across inputs (ties by port): deterministic, but a node waits
    /// for a head message on every open input and holds what the others deliver meanwhile.
    TimeOrdered,
    /// As they arrive. For nodes whose output does not depend on the interleaving of their
    /// inputs (a log keyed by sensor time): a late input (estimates come a batch after the
    /// events) then costs no buffering of the early ones.
    Arrival,
}

/// A running node. Sources implement `produce`; transforms and sinks `process`; all may
/// `finish` at end of stream. State lives in the struct; no global state.
pub trait Operator: Send {
    /// How the runtime feeds this node's inputs (see [`FanIn`]).
    fn fan_in(&self) -> FanIn {
        FanIn::TimeOrdered
    }

    /// Sources: emit the next messages; `Ok(false)` when exhausted.
    fn produce(&mut self, _out: &mut Outputs) -> Result<bool, OpError> {
        Ok(false)
    }

    /// One message on input port `port` (index into the op's `inputs`).
    fn process(&mut self, _port: usize, _msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        Ok(())
    }

    /// End of stream on all inputs (or, for sources, after the last `produce`).
    fn finish(&mut self, _out: &mut Outputs) -> Result<(), OpError> {
        Ok(())
    }

    /// CPU spent for this node by threads it started (a logger's encoder and writer), read
    /// after `finish`; the node's `cpu_ms` adds it to its own thread's.
    fn helper_cpu(&self) -> Option<std::time::Duration> {
        None
    }
}

/// A range that depends on another field (a declared one belongs on the field, `#[param(range)]`):
/// NaN fails every range.
pub fn check_range(problems: &mut Vec<ParamProblem>, field: &str, value: f64, min: f64, max: f64) {
    push_out_of_range(problems, field, &value, min, max);
}

/// [`check_range`] for integers.
pub fn check_int_range(problems: &mut Vec<ParamProblem>, field: &str, value: i64, min: i64, max: i64) {
    push_out_of_range(problems, field, &value, min as f64, max as f64);
}

fn push_out_of_range(problems: &mut Vec<ParamProblem>, field: &str, value: &dyn eventpro_params::InRange, min: f64, max: f64) {
    let mut found = Vec::new();
    value.check_in(field, min, max, &mut found);
    problems.extend(found.into_iter().map(ParamProblem::from));
}

/// Fixed windows of sensor time, aligned to multiples of their length so they do not depend
/// on packet sizes. `advance(t)` returns the start of the window that `t` closes, if any.
#[derive(Clone, Copy, Debug)]
pub struct Windows {
    pub len_us: i64,
    current: Option<i64>,
}

impl Windows {
    pub fn new(len_us: i64) -> Windows {
        Windows { len_us, current: None }
    }

    #[inline]
    pub fn advance(&mut self, t: i64) -> Option<i64> {
        let start = t.div_euclid(self.len_us) * self.len_us;
        match self.current.replace(start) {
            Some(s) if s != start => Some(s),
            _ => None,
        }
    }

    /// Splits a packet's (sorted) times into runs inside one window each: `(closed, range)`
    /// where `closed` is the start of the window the run's first event closes, if any.
    pub fn segments(&mut self, t: &[i64]) -> Vec<(Option<i64>, std::ops::Range<usize>)> {
        let mut runs = Vec::new();
        let mut i = 0;
        while i < t.len() {
            let closed = self.advance(t[i]);
            let end_t = self.current.map_or(i64::MAX, |s| s.saturating_add(self.len_us));
            let end = i + t[i..].partition_point(|&x| x < end_t).max(1);
            runs.push((closed, i..end));
            i = end;
        }
        runs
    }

    /// The open window's start, closing it (end of stream).
    pub fn finish(&mut self) -> Option<i64> {
        self.current.take()
    }
}

/// `Ok(v)` when there are no problems.
pub fn checked<T>(problems: Vec<ParamProblem>, v: T) -> Result<T, Vec<ParamProblem>> {
    if problems.is_empty() { Ok(v) } else { Err(problems) }
}
