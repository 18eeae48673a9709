//! Plain column tables that operators emit, and their atomic Parquet/CSV writer (polars).

use std::path::{Path, PathBuf};

use polars::prelude::*;

/// Values of one column.
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    I64(Vec<i64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    I8(Vec<i8>),
    F64(Vec<f64>),
    OptF64(Vec<Option<f64>>),
    Str(Vec<String>),
    Bool(Vec<bool>),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::I64(v) => v.len(),
            ColumnData::U64(v) => v.len(),
            ColumnData::U32(v) => v.len(),
            ColumnData::I8(v) => v.len(),
            ColumnData::F64(v) => v.len(),
            ColumnData::OptF64(v) => v.len(),
            ColumnData::Str(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn type_name(&self) -> &'static str {
        match self {
            ColumnData::I64(_) => "i64",
            ColumnData::U64(_) => "u64",
            ColumnData::U32(_) => "u32",
            ColumnData::I8(_) => "i8",
            ColumnData::F64(_) => "f64",
            ColumnData::OptF64(_) => "f64?",
            ColumnData::Str(_) => "str",
            ColumnData::Bool(_) => "bool",
        }
    }

    /// Values `range` (panics outside the column, like slicing).
    pub fn slice(&self, r: std::ops::Range<usize>) -> ColumnData {
        match self {
            ColumnData::I64(v) => ColumnData::I64(v[r].to_vec()),
            ColumnData::U64(v) => ColumnData::U64(v[r].to_vec()),
            ColumnData::U32(v) => ColumnData::U32(v[r].to_vec()),
            ColumnData::I8(v) => ColumnData::I8(v[r].to_vec()),
            ColumnData::F64(v) => ColumnData::F64(v[r].to_vec()),
            ColumnData::OptF64(v) => ColumnData::OptF64(v[r].to_vec()),
            ColumnData::Str(v) => ColumnData::Str(v[r].to_vec()),
            ColumnData::Bool(v) => ColumnData::Bool(v[r].to_vec()),
        }
    }

    /// Appends `other`; `false` when the types differ.
    fn append(&mut self, other: &ColumnData) -> bool {
        match (self, other) {
            (ColumnData::I64(a), ColumnData::I64(b)) => a.extend_from_slice(b),
            (ColumnData::U64(a), ColumnData::U64(b)) => a.extend_from_slice(b),
            (ColumnData::U32(a), ColumnData::U32(b)) => a.extend_from_slice(b),
            (ColumnData::I8(a), ColumnData::I8(b)) => a.extend_from_slice(b),
            (ColumnData::F64(a), ColumnData::F64(b)) => a.extend_from_slice(b),
            (ColumnData::OptF64(a), ColumnData::OptF64(b)) => a.extend_from_slice(b),
            (ColumnData::Str(a), ColumnData::Str(b)) => a.extend_from_slice(b),
            (ColumnData::Bool(a), ColumnData::Bool(b)) => a.extend_from_slice(b),
            _ => return false,
        }
        true
    }

    fn to_polars(&self, name: &str) -> Column {
        let name = PlSmallStr::from(name);
        match self {
            ColumnData::I64(v) => Column::new(name, v),
            ColumnData::U64(v) => Column::new(name, v),
            ColumnData::U32(v) => Column::new(name, v),
            ColumnData::I8(v) => Column::new(name, v),
            ColumnData::F64(v) => Column::new(name, v),
            ColumnData::OptF64(v) => Column::new(name, v),
            ColumnData::Str(v) => Column::new(name, v),
            ColumnData::Bool(v) => Column::new(name, v),
        }
    }
}

/// A named column with its unit (empty when dimensionless), for documentation.
#[derive(Clone, Debug, PartialEq)]
pub struct TableColumn {
    pub name: String,
    pub unit: &'static str,
    pub data: ColumnData,
}

/// Columns of equal length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    pub columns: Vec<TableColumn>,
}

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("column `{name}` has {len} rows where the table has {rows}")]
    Ragged { name: String, len: usize, rows: usize },
    #[error("rows do not fit the table: expected columns {expected}, got {got}")]
    Schema { expected: String, got: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Polars { path: PathBuf, source: PolarsError },
    #[error("{}: column `{name}`: {message}", path.display())]
    Column { path: PathBuf, name: String, message: String },
}

/// A column a reader needs is absent or of another type.
#[derive(Debug, thiserror::Error)]
pub enum ColumnError {
    #[error("no column `{name}`")]
    Missing { name: String },
    #[error("column `{name}` is {found}: expected {expected}")]
    Type { name: String, found: &'static str, expected: &'static str },
}

impl Table {
    pub fn new() -> Self {
        Table::default()
    }

    /// Builder-style column addition.
    pub fn with(mut self, name: &str, unit: &'static str, data: ColumnData) -> Self {
        self.columns.push(TableColumn { name: name.to_string(), unit, data });
        self
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.data.len())
    }

    /// Rows `range` of every column.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Table {
        let columns =
            self.columns.iter().map(|c| TableColumn { name: c.name.clone(), unit: c.unit, data: c.data.slice(range.clone()) }).collect();
        Table { columns }
    }

    pub fn column(&self, name: &str) -> Option<&ColumnData> {
        self.columns.iter().find(|c| c.name == name).map(|c| &c.data)
    }

    /// A required `f64` column.
    pub fn f64s(&self, name: &str) -> Result<&[f64], ColumnError> {
        match self.required(name)? {
            ColumnData::F64(v) => Ok(v),
            other => Err(ColumnError::Type { name: name.into(), found: other.type_name(), expected: "f64" }),
        }
    }

    /// A required `i64` column.
    pub fn i64s(&self, name: &str) -> Result<&[i64], ColumnError> {
        match self.required(name)? {
            ColumnData::I64(v) => Ok(v),
            other => Err(ColumnError::Type { name: name.into(), found: other.type_name(), expected: "i64" }),
        }
    }

    /// A required string column.
    pub fn strs(&self, name: &str) -> Result<&[String], ColumnError> {
        match self.required(name)? {
            ColumnData::Str(v) => Ok(v),
            other => Err(ColumnError::Type { name: name.into(), found: other.type_name(), expected: "str" }),
        }
    }

    fn required(&self, name: &str) -> Result<&ColumnData, ColumnError> {
        self.column(name).ok_or_else(|| ColumnError::Missing { name: name.into() })
    }

    fn signature(&self) -> String {
        self.columns.iter().map(|c| format!("{}: {}", c.name, c.data.type_name())).collect::<Vec<_>>().join(", ")
    }

    pub fn check(&self) -> Result<(), TableError> {
        let rows = self.rows();
        for c in &self.columns {
            if c.data.len() != rows {
                return Err(TableError::Ragged { name: c.name.clone(), len: c.data.len(), rows });
            }
        }
        Ok(())
    }

    /// Appends the rows of `other`, which must have the same columns and types.
    pub fn append(&mut self, other: &Table) -> Result<(), TableError> {
        other.check()?;
        if self.columns.is_empty() {
            self.columns = other.columns.clone();
            return Ok(());
        }
        let same_names =
            self.columns.len() == other.columns.len() && self.columns.iter().zip(&other.columns).all(|(a, b)| a.name == b.name);
        if !same_names {
            return Err(TableError::Schema { expected: self.signature(), got: other.signature() });
        }
        let expected = self.signature();
        for (a, b) in self.columns.iter_mut().zip(&other.columns) {
            if !a.data.append(&b.data) {
                return Err(TableError::Schema { expected, got: other.signature() });
            }
        }
        Ok(())
    }

    pub fn to_dataframe(&self) -> Result<DataFrame, PolarsError> {
        let cols = self.columns.iter().map(|c| c.data.to_polars(&c.name)).collect();
        DataFrame::new(self.rows(), cols)
    }

    /// Writes `<dir>/<name>.parquet` and/or `.csv`, each via a temporary file renamed into
    /// place, so a crash never leaves a half-written table. Returns the written paths.
    pub fn write(&self, dir: &Path, name: &str, parquet: bool, csv: bool) -> Result<Vec<PathBuf>, TableError> {
        self.check()?;
        std::fs::create_dir_all(dir).map_err(|source| TableError::Io { path: dir.to_path_buf(), source })?;
        let mut df = self.to_dataframe().map_err(|source| TableError::Polars { path: dir.join(name), source })?;
        let mut written = Vec::new();
        if parquet {
            let path = dir.join(format!("{name}.parquet"));
            // A frame under one row group is written as one batch of its chunks (ours are one
            // a column): the row group `finish` would make of it, without re-chunking it through
            // empty series, whose first use fills an 8 MiB zero buffer (see `csv_header`).
            // A larger frame is split into row groups by `finish`, as before.
            write_atomic(&path, |out| {
                if df.height() >= POLARS_ROW_GROUP_ROWS {
                    return ParquetWriter::new(out).finish(&mut df).map(|_| ());
                }
                df.align_chunks_par();
                let mut writer = ParquetWriter::new(out).batched(df.schema())?;
                writer.write_batch(&df)?;
                writer.finish().map(|_| ())
            })?;
            written.push(path);
        }
        if csv {
            let path = dir.join(format!("{name}.csv"));
            // The header is ours: polars' header writer builds an empty null array, whose first
            // use fills an 8 MiB zero buffer (perf: a quarter of a 1 ms recording's CPU went to
            // that fill and its page faults).
            write_atomic(&path, |out| {
                std::io::Write::write_all(out, csv_header(&df).as_bytes()).map_err(PolarsError::from)?;
                CsvWriter::new(out).include_header(false).finish(&mut df)
            })?;
            written.push(path);
        }
        Ok(written)
    }
}

/// `ParquetWriter`'s default row group, rows.
const POLARS_ROW_GROUP_ROWS: usize = 512 * 512;

/// The CSV header line polars writes by default: the column names, each quoted when empty or
/// holding a comma, a quote or a line break (inner quotes doubled).
fn csv_header(df: &DataFrame) -> String {
    let field = |name: &str| {
        if name.is_empty() || name.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", name.replace('"', "\"\""))
        } else {
            name.to_string()
        }
    };
    let names: Vec<String> = df.get_column_names().into_iter().map(|n| field(n.as_str())).collect();
    names.join(",") + "\n"
}

/// Polars' writers issue a `write` per column chunk and per CSV row: buffered, a small
/// table is a few system calls instead of thousands (a run's metrics table took 2,398).
/// Written beside the table and renamed over it, so that no reader sees a partial table; not
/// flushed to the disk (`fsync`) before the rename: a run's tables can be written again, and
/// a run waited 0.5-7.5 ms on each of its four flushes (`strace -T`), a few per cent of a
/// 0.2 s recording's wall time (docs/decisions.md, session 25).
fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), PolarsError>,
) -> Result<(), TableError> {
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let io = |source| TableError::Io { path: path.to_path_buf(), source };
    let mut out = std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(&tmp).map_err(io)?);
    write(&mut out).map_err(|source| TableError::Polars { path: path.to_path_buf(), source })?;
    drop(out.into_inner().map_err(|e| io(e.into_error()))?);
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a `.parquet` or a `.csv` (with a header) table, by extension.
pub fn read_table(path: &Path) -> Result<DataFrame, TableError> {
    if path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        let polars_err = |source| TableError::Polars { path: path.to_path_buf(), source };
        return CsvReadOptions::default()
            .with_has_header(true)
            .try_into_reader_with_file_path(Some(path.to_path_buf()))
            .map_err(polars_err)?
            .finish()
            .map_err(polars_err);
    }
    read_parquet(path)
}

/// The named columns of a table file (as [`read_table`]) cast to `f64`, in order; an
/// error names the file and the absent, null-holding or non-numeric column.
pub fn read_f64_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, TableError> {
    f64_columns(&read_table(path)?, path, names)
}

/// [`read_f64_columns`] of a table already read from `path` (which errors name).
pub fn f64_columns(df: &DataFrame, path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, TableError> {
    let column_err = |name: &str, message: String| TableError::Column { path: path.to_path_buf(), name: name.into(), message };
    names
        .iter()
        .map(|&name| {
            let have = || df.get_column_names().iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ");
            let c = df.column(name).map_err(|_| column_err(name, format!("absent (columns: {})", have())))?;
            let s = c.as_materialized_series().cast(&DataType::Float64).map_err(|e| column_err(name, e.to_string()))?;
            let values = s.f64().map_err(|e| column_err(name, e.to_string()))?;
            (0..values.len()).map(|i| values.get(i).ok_or_else(|| column_err(name, format!("row {}: empty", i + 1)))).collect()
        })
        .collect()
}

pub fn read_parquet(path: &Path) -> Result<DataFrame, TableError> {
    let file = std::fs::File::open(path).map_err(|source| TableError::Io { path: path.to_path_buf(), source })?;
    ParquetReader::new(file).finish().map_err(|source| TableError::Polars { path: path.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_tables_are_polars_own_format_and_read_back() {
        let names = ["t_us", "a,b", "say \"hi\"", "line\nbreak", "plain"];
        let mut table = Table::new();
        for (k, name) in names.iter().enumerate() {
            table = table.with(name, "", ColumnData::I64(vec![k as i64, 10 + k as i64]));
        }
        let mut df = table.to_dataframe().expect("frame");
        let mut polars_csv = Vec::new();
        CsvWriter::new(&mut polars_csv).include_header(true).finish(&mut df).expect("polars csv");
        let dir = std::env::temp_dir().join(format!("eventpro-table-{}", std::process::id()));
        let written = table.write(&dir, "t", true, true).expect("write");
        let ours = std::fs::read(&written[1]).expect("csv");
        assert_eq!(String::from_utf8_lossy(&ours), String::from_utf8_lossy(&polars_csv));
        // Parquet keeps the names as they are (polars' CSV reader keeps a header's doubled
        // quotes doubled, as it did before our header).
        let back = read_table(&written[0]).expect("read back");
        assert_eq!(back.get_column_names().iter().map(|n| n.as_str()).collect::<Vec<_>>(), names);
        assert_eq!(back.column("plain").expect("column").as_materialized_series().i64().expect("i64").get(1), Some(14));
        assert_eq!(read_table(&written[1]).expect("read back").height(), 2);
        // A frame of more than one row group goes through polars' own splitting.
        let rows = POLARS_ROW_GROUP_ROWS + 7;
        let big = Table::new().with("k", "", ColumnData::U64((0..rows as u64).collect()));
        let written = big.write(&dir, "big", true, false).expect("write");
        let back = read_table(&written[0]).expect("read back");
        assert_eq!(back.height(), rows);
        assert_eq!(back.column("k").expect("column").as_materialized_series().u64().expect("u64").get(rows - 1), Some(rows as u64 - 1));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
