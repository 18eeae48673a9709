//! `sink.table`: collects rows and writes `tables/<name>.parquet` and `.csv` in the run
//! directory at the end of the stream (also when the run was aborted: what arrived is kept,
//! and the run's provenance says it is incomplete). A `trial` column comes first.

use eventpro_graph::{
    BuildContext, ColumnData, Message, OpError, OpSpec, Operator, OperatorFactory, Outputs, ParamProblem, Params, PortSpec, PortType,
    PrepareContext, Role, Table, checked, params_schema, prepare,
};
use serde::{Deserialize, Serialize};

pub const SPEC: OpSpec = OpSpec {
    name: "sink.table",
    role: Role::Sink,
    doc: "Writes the rows it receives as a polars table, tables/<name>.parquet and tables/<name>.csv, atomically \
          (temporary file + rename), with a leading `trial` column.",
    inputs: &[PortSpec::new("rows", PortType::Rows, "rows to write")],
    outputs: &[],
    params_schema: params_schema::<TableSinkParams>,
    prepare: prepare::<TableSink>,
};

#[eventpro_params::params]
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TableSinkParams {
    /// Table name: lowercase letters, digits and `_` (the file stem).
    pub name: String,
    /// Write Parquet.
    #[param(default = true)]
    pub parquet: bool,
    /// Write CSV.
    #[param(default = true)]
    pub csv: bool,
}

impl Params for TableSinkParams {
    type Checked = TableSinkParams;

    fn check(self, _ctx: &PrepareContext) -> Result<Self, Vec<ParamProblem>> {
        let mut problems: Vec<ParamProblem> = super::file_stem_problem(&self.name).into_iter().collect();
        if self.name == "metrics" {
            problems.push(ParamProblem::field("name", "`metrics` is the runtime's own table; choose another name"));
        }
        if !self.parquet && !self.csv {
            problems.push(ParamProblem::field("csv", "at least one of `parquet` and `csv` must be true"));
        }
        checked(problems, self)
    }
}

pub struct TableSink {
    params: TableSinkParams,
    dir: std::path::PathBuf,
    trial: String,
    table: Table,
}

impl OperatorFactory for TableSink {
    type Params = TableSinkParams;

    fn build(params: TableSinkParams, ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(TableSink { params, dir: ctx.run_dir.join("tables"), trial: ctx.trial.clone(), table: Table::new() }))
    }
}

impl Operator for TableSink {
    fn process(&mut self, _port: usize, msg: &Message, _out: &mut Outputs) -> Result<(), OpError> {
        if let Some(rows) = msg.to_table() {
            self.table.append(&rows)?;
        }
        Ok(())
    }

    fn finish(&mut self, _out: &mut Outputs) -> Result<(), OpError> {
        let mut table = std::mem::take(&mut self.table);
        let n = table.rows();
        table.columns.insert(
            0,
            eventpro_graph::table::TableColumn { name: "trial".into(), unit: "", data: ColumnData::Str(vec![self.trial.clone(); n]) },
        );
        table.write(&self.dir, &self.params.name, self.params.parquet, self.params.csv)?;
        Ok(())
    }
}
