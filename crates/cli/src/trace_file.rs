//! The `--trace` file of a run: CSV in the measured-log format of `airloop-analysis` (so that
//! `airloop analyze` reads a simulated trace the same way as a bench log), or Parquet with the
//! same columns for data tools (pandas, polars, DuckDB); `analyze` reads both.
//!
//! The columns `analyze` reads (time, pressures, powers) are written with all the digits of
//! their f64 (the shortest text that reads back to the same number), so that a trace analysed
//! gives the run's indicators to round-off, not to the 0.1 Pa of a fixed format. The columns
//! only for people and plots (Γ, volumes, angles, flows) keep four decimals.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use airloop_analysis::{AnalysisError, LogCsvOptions, MeasuredLog, log_from_columns, open_log_file};
use airloop_engine::Trace;
use parquet::data_type::{BoolType, DoubleType};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

enum Format {
    Csv,
    Parquet,
}

fn format_of(path: &Path) -> Result<Format, String> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("csv") => Ok(Format::Csv),
        Some("parquet") => Ok(Format::Parquet),
        _ => Err(format!(
            "trace file '{}': the extension must be .csv or .parquet",
            path.display()
        )),
    }
}

/// Refuses file types this build cannot write, before the run starts.
pub fn check_path(path: &Path) -> Result<(), String> {
    format_of(path).map(|_| ())
}

enum Values {
    /// Written with every digit (read back by `analyze`).
    Exact(Vec<f64>),
    /// Written with four decimals in CSV (for people and plots).
    F64(Vec<f64>),
    Bool(Vec<bool>),
}

/// True for a `.parquet` path (which `analyze` reads as a trace).
pub fn is_parquet(path: &Path) -> bool {
    matches!(format_of(path), Ok(Format::Parquet))
}

/// Columns: `t_s`, `p_<node>_kpa` (gauge), `valve_<name>` (command 0/1), `gamma_<name>`
/// (open degree), `volume_<node>_ml`, `theta_<actuator>_deg` (bending angle),
/// `flow_<passage>_g_s` (signed mass flow, positive from `from` to `to`), `pump` (0/1),
/// `pump_power_w`, `valves_power_w` (all valves; not `valve_…`, which a log reader takes for a
/// valve command), `cycle_start` (1 at the sample where a controller cycle starts). The log
/// reader of `airloop analyze` ignores the volume, angle and flow columns.
fn columns(trace: &Trace, p_atm_pa: f64, cycle_starts_s: &[f64]) -> Vec<(String, Values)> {
    let mut cols = vec![("t_s".to_string(), Values::Exact(trace.t_s.clone()))];
    for (n, p) in trace.node_names.iter().zip(&trace.p_abs_pa) {
        cols.push((
            format!("p_{n}_kpa"),
            Values::Exact(p.iter().map(|p| (p - p_atm_pa) / 1e3).collect()),
        ));
    }
    for (n, c) in trace.valve_names.iter().zip(&trace.command) {
        cols.push((format!("valve_{n}"), Values::Bool(c.clone())));
    }
    for (n, g) in trace.valve_names.iter().zip(&trace.gamma) {
        cols.push((format!("gamma_{n}"), Values::F64(g.clone())));
    }
    for (n, v) in trace.node_names.iter().zip(&trace.volume_m3) {
        cols.push((
            format!("volume_{n}_ml"),
            Values::F64(v.iter().map(|v| v * 1e6).collect()),
        ));
    }
    for (n, th) in trace.actuator_names.iter().zip(&trace.theta_rad) {
        cols.push((
            format!("theta_{n}_deg"),
            Values::F64(th.iter().map(|t| t.to_degrees()).collect()),
        ));
    }
    for (n, q) in trace.passage_names.iter().zip(&trace.passage_flow_kg_s) {
        cols.push((
            format!("flow_{n}_g_s"),
            Values::F64(q.iter().map(|q| q * 1e3).collect()),
        ));
    }
    if !trace.pump_on.is_empty() {
        cols.push(("pump".into(), Values::Bool(trace.pump_on.clone())));
    }
    if !trace.pump_power_w.is_empty() {
        cols.push(("pump_power_w".into(), Values::Exact(trace.pump_power_w.clone())));
    }
    if !trace.valve_power_w.is_empty() {
        cols.push(("valves_power_w".into(), Values::Exact(trace.valve_power_w.clone())));
    }
    // The run's own cycle boundaries, so that `analyze` need not guess them from a valve.
    cols.push((
        "cycle_start".into(),
        Values::Bool(airloop_analysis::mark_first_samples(&trace.t_s, cycle_starts_s)),
    ));
    cols
}

/// Writes the trace as CSV or Parquet, by the file's extension, whole or not at all
/// ([`crate::atomic::write_atomic`]). `cycle_starts_s`: the run's cycle boundaries
/// (`Outcome::cycle_ends_s`).
pub fn write(path: &Path, trace: &Trace, p_atm_pa: f64, cycle_starts_s: &[f64]) -> Result<(), String> {
    let format = format_of(path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    let cols = columns(trace, p_atm_pa, cycle_starts_s);
    crate::atomic::write_atomic(path, |tmp| match format {
        Format::Csv => write_csv(tmp, &cols, trace.len()).map_err(|e| e.to_string()),
        Format::Parquet => write_parquet(tmp, &cols).map_err(|e| e.to_string()),
    })
    .map_err(|e| format!("trace file '{}': {e}", path.display()))
}

/// Reads a Parquet trace (or any Parquet log with the measured-log columns) as `analyze` reads
/// a CSV log: a regular file, bounded by `options.max_bytes` in file size and in decoded values.
pub fn read_parquet_log(path: &Path, options: &LogCsvOptions) -> Result<MeasuredLog, AnalysisError> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let input = open_log_file(path, options.max_bytes)?;
    drop(input);
    let fail = |e: parquet::errors::ParquetError| AnalysisError::Csv(format!("Parquet: {e}"));
    let file = File::open(path).map_err(|e| AnalysisError::Csv(format!("cannot open '{}': {e}", path.display())))?;
    let reader = SerializedFileReader::new(file).map_err(fail)?;
    let meta = reader.metadata().file_metadata();
    let names: Vec<String> = meta
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    let rows = u64::try_from(meta.num_rows()).unwrap_or(0);
    if rows.saturating_mul(names.len() as u64).saturating_mul(8) > options.max_bytes {
        return Err(AnalysisError::TooLarge {
            limit_bytes: options.max_bytes,
        });
    }
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(rows as usize); names.len()];
    for row in reader.get_row_iter(None).map_err(fail)? {
        let row = row.map_err(fail)?;
        for (j, (name, field)) in row.get_column_iter().enumerate() {
            let v = match field {
                Field::Double(x) => *x,
                Field::Float(x) => f64::from(*x),
                Field::Bool(b) => f64::from(u8::from(*b)),
                Field::Int(x) => f64::from(*x),
                Field::Long(x) => *x as f64,
                Field::Null => f64::NAN,
                other => {
                    return Err(AnalysisError::Parse {
                        column: name.clone(),
                        row: airloop_analysis::RowRef::Sample(columns[j].len()),
                        text: other.to_string(),
                        expected: "a number",
                    });
                }
            };
            columns[j].push(v);
        }
    }
    log_from_columns(&names, columns, options)
}

fn write_csv(path: &Path, cols: &[(String, Values)], rows: usize) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(cols.iter().map(|(n, _)| n.as_str()))?;
    let mut row: Vec<String> = Vec::with_capacity(cols.len());
    for i in 0..rows {
        row.clear();
        for (_, v) in cols {
            row.push(match v {
                // `{}` of an f64 is the shortest text that parses back to the same number.
                Values::Exact(x) => format!("{}", x[i]),
                Values::F64(x) => format!("{:.4}", x[i]),
                Values::Bool(b) => u8::from(b[i]).to_string(),
            });
        }
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}

fn write_parquet(path: &Path, cols: &[(String, Values)]) -> Result<(), parquet::errors::ParquetError> {
    use parquet::basic::{Repetition, Type as Physical};
    let fields = cols
        .iter()
        .map(|(name, v)| {
            let physical = match v {
                Values::Exact(_) | Values::F64(_) => Physical::DOUBLE,
                Values::Bool(_) => Physical::BOOLEAN,
            };
            Type::primitive_type_builder(name, physical)
                .with_repetition(Repetition::REQUIRED)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let schema = Arc::new(Type::group_type_builder("trace").with_fields(fields).build()?);
    let props = Arc::new(
        WriterProperties::builder()
            .set_compression(parquet::basic::Compression::SNAPPY)
            .build(),
    );
    let file = File::create(path).map_err(|e| parquet::errors::ParquetError::External(Box::new(e)))?;
    let mut writer = SerializedFileWriter::new(file, schema, props)?;
    let mut group = writer.next_row_group()?;
    for (_, v) in cols {
        let mut col = group
            .next_column()?
            .ok_or_else(|| parquet::errors::ParquetError::General("column count".into()))?;
        match v {
            Values::Exact(x) | Values::F64(x) => {
                col.typed::<DoubleType>().write_batch(x, None, None)?;
            }
            Values::Bool(b) => {
                col.typed::<BoolType>().write_batch(b, None, None)?;
            }
        }
        col.close()?;
    }
    group.close()?;
    writer.close()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    fn small_trace() -> Trace {
        Trace {
            node_names: vec!["tank".into(), "c1".into()],
            valve_names: vec!["inlet1".into()],
            t_s: vec![0.0, 0.001, 0.002],
            p_abs_pa: vec![vec![226_325.0; 3], vec![101_325.0, 111_325.0, 121_325.0]],
            command: vec![vec![true, true, false]],
            gamma: vec![vec![0.0, 0.005, 0.01]],
            pump_on: vec![false; 3],
            pump_power_w: vec![0.0; 3],
            valve_power_w: vec![2.5, 2.5, 0.0],
            ..Trace::default()
        }
    }

    #[test]
    fn csv_trace_reads_back_bit_for_bit_with_the_cycle_starts() {
        let dir = std::env::temp_dir().join(format!("airloop-trace-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.csv");
        let mut trace = small_trace();
        trace.t_s = vec![0.0, 0.1 + 0.2, 0.7]; // 0.30000000000000004: not 0.300000
        trace.p_abs_pa[0][1] = 226_325.123_456_789_1;
        trace.pump_power_w = vec![11.188_795_773_282_974; 3];
        write(&path, &trace, 101_325.0, &[0.1 + 0.2]).unwrap();
        let log = airloop_analysis::read_log_csv_path(&path, &LogCsvOptions::default()).unwrap();
        assert_eq!(log.record.t_s(), trace.t_s.as_slice());
        assert_eq!(log.record.pump_power_w().unwrap(), trace.pump_power_w.as_slice());
        assert_eq!(log.record.valve_power_w().unwrap(), trace.valve_power_w.as_slice());
        assert_eq!(log.record.cycle_starts_s().unwrap(), &[0.1 + 0.2]);
        // gauge kPa and back: round-off of the two conversions only
        assert!((log.record.p_tank_abs_pa()[1] - 226_325.123_456_789_1).abs() < 1e-9);
        let parquet = dir.join("t.parquet");
        write(&parquet, &trace, 101_325.0, &[0.1 + 0.2]).unwrap();
        let from_parquet = read_parquet_log(&parquet, &LogCsvOptions::default()).unwrap();
        assert_eq!(from_parquet.record, log.record);
        assert!(is_parquet(&parquet) && !is_parquet(&path));
    }

    #[test]
    fn parquet_trace_reads_back_with_the_csv_columns_and_values() {
        let dir = std::env::temp_dir().join(format!("airloop-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.parquet");
        write(&path, &small_trace(), 101_325.0, &[0.001]).unwrap();
        let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
        assert_eq!(reader.metadata().file_metadata().num_rows(), 3);
        let rows: Vec<_> = reader.get_row_iter(None).unwrap().map(|r| r.unwrap()).collect();
        let names: Vec<String> = rows[0].get_column_iter().map(|(n, _)| n.clone()).collect();
        let mut csv_names: Vec<String> = columns(&small_trace(), 101_325.0, &[0.001])
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        assert_eq!(names, std::mem::take(&mut csv_names));
        let row2: Vec<&Field> = rows[2].get_column_iter().map(|(_, f)| f).collect();
        assert_eq!(row2[2], &Field::Double(20.0)); // p_c1_kpa, gauge
        assert_eq!(row2[3], &Field::Bool(false)); // valve_inlet1
        assert!(check_path(Path::new("x.txt")).is_err());
    }
}
