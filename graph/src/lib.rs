//! eventpro's graph layer: the YAML schema and its validation, the operator registry, the
//! messages on edges, the actor runtime with its metrics, and run directories.

pub mod compose;
pub mod cpu_time;
pub mod diag;
pub mod message;
pub mod registry;
pub mod run;
pub mod runtime;
pub mod schema;
pub mod shard;
pub mod spec;
pub mod table;
pub mod validate;
pub mod yaml;

pub use diag::{Diagnostic, Diagnostics};
pub use eventpro_events as events;
pub use message::{
    EventBatch, EventMsg, Message, ModelMsg, PortType, PropellerEvents, PropellerTruth, RowsMsg, SpeedEstimate, SpeedMsg, TruthMsg,
    WarpedImage,
};
pub use registry::{
    BuildContext, FanIn, NoParams, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PrepareContext,
    Registry, Role, Windows, check_int_range, check_range, checked, prepare, schema as params_schema,
};
pub use table::{ColumnData, ColumnError, Table, TableError};
