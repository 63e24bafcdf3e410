//! `airloop sweep SYSTEM`: a grid of working points, in parallel.

use std::path::PathBuf;

use airloop_control::Mechanism;
use airloop_lab::{ResultRow, RowContent, SweepGrid};
use clap::Args;

use super::{
    Given, PlotFormat, Result, RunSettings, check_experiment, checked_mechanisms, experiment_of, label, parse_mechanism,
};
use crate::figures::sweep_figures;
use crate::plot::render;
use crate::systems;
use crate::units::{self, PressureSet, Pressures, kpa, table_num as num};
use airloop_config::Program;

const EXAMPLES: &str = "\
Examples:
  airloop sweep double_bellows --p-high 50kPa..100kPa:10kPa --dp 5kPa,10kPa,15kPa --mechanism dido,iear
  airloop sweep double_bellows --p-high 0.5bar..1bar:0.25bar --jobs 2 --out runs/sweep.csv --format png
  airloop --json sweep double_bellows --p-high 60kPa,80kPa --duration 30s
  airloop sweep quadruped --p-high 40kPa..90kPa:1kPa --row core --out runs/fast.csv

Ranges are LO..HI:STEP (HI included), lists are comma-separated; every value needs a unit.
Δp varies only for IEAR and IEAR+EEAR. Plots of f and e against p_high are written beside the
CSV as <stem>_frequency.<ext> and <stem>_energy.<ext>.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct SweepArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// p_high values, gauge (or `abs`, against the system's atmosphere): LO..HI:STEP or a comma list [default: the system's]
    #[arg(long, value_name = "SET", value_parser = units::sweep_pressure_set)]
    pub p_high: Option<Pressures>,
    /// Δp values (IEAR): LO..HI:STEP or a comma list [default: the system's]
    #[arg(long, value_name = "SET", value_parser = units::sweep_difference_set)]
    pub dp: Option<PressureSet>,
    /// Mechanisms, comma-separated [default: all the system supports]
    #[arg(long, value_delimiter = ',', value_parser = parse_mechanism)]
    pub mechanism: Vec<Mechanism>,
    #[command(flatten)]
    pub settings: RunSettings,
    /// Worker threads [default: the number of cores]
    #[arg(long, short = 'j', value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
    /// What each row holds: `full`, every field; `core`, the paper's indicators, strokes and walk
    /// at under half the cost per run (the exergy and Figure S1 columns are then NaN)
    #[arg(long, value_name = "full|core", default_value = "full")]
    pub row: RowContent,
    /// Results file, by its extension: .csv, or .parquet (with the grid's identity, for `airloop merge`)
    #[arg(long, value_name = "FILE.csv|FILE.parquet", default_value = "airloop-out/sweep.csv")]
    pub out: PathBuf,
    /// Plot format
    #[arg(long, value_enum, default_value_t)]
    pub format: PlotFormat,
    /// Write no plots
    #[arg(long)]
    pub no_plots: bool,
    /// Largest number of runs the grid may have (mechanisms × p_high × Δp), checked before any starts
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_RUNS, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_runs: u64,
    /// Run only slice I of N of the grid (1-based) and write it as Parquet for `airloop merge`
    /// [default: SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when both are set]
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}

/// The slice of the grid one process runs: `index` of `count`, 1-based.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// `--shard I/N`, or the Slurm array variables when it is not given; `None` runs the whole grid.
/// Errors name the option or variable the value came from.
fn shard_of(arg: Option<&str>, env: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>> {
    let number = |text: &str, what: &str, from: &str| {
        text.trim().parse::<usize>().map_err(|_| {
            format!(
                "{from}: {what} '{}' is not a whole number; give I/N with 1 <= I <= N, e.g. --shard 2/8",
                text.trim()
            )
        })
    };
    let (index, count, from) = if let Some(a) = arg {
        let from = format!("--shard {a}");
        let (i, n) = a
            .split_once('/')
            .ok_or_else(|| format!("{from}: give I/N (slice I of N, 1 <= I <= N), e.g. --shard 2/8"))?;
        (number(i, "I", &from)?, number(n, "N", &from)?, from)
    } else {
        match (env("SLURM_ARRAY_TASK_ID"), env("SLURM_ARRAY_TASK_COUNT")) {
            (Some(i), Some(n)) => {
                let from = format!("SLURM_ARRAY_TASK_ID={i}, SLURM_ARRAY_TASK_COUNT={n}");
                (
                    number(&i, "SLURM_ARRAY_TASK_ID", &from)?,
                    number(&n, "SLURM_ARRAY_TASK_COUNT", &from)?,
                    from,
                )
            }
            _ => return Ok(None),
        }
    };
    airloop_lab::SweepGrid::shard_runs(0, index, count).map_err(|e| {
        let hint = if arg.is_none() {
            "; number the array from 1 (sbatch --array=1-N) or pass --shard I/N"
        } else {
            ""
        };
        format!("{from}: {e}{hint}")
    })?;
    Ok(Some(Shard { index, count }))
}

const DEFAULT_MAX_RUNS: u64 = airloop_lab::DEFAULT_MAX_SWEEP_RUNS as u64;

pub fn run(args: &SweepArgs, json: bool) -> Result<()> {
    let shard = shard_of(args.shard.as_deref(), |k| std::env::var(k).ok())?;
    let parquet = match args.out.extension().and_then(|e| e.to_str()) {
        Some("csv") => false,
        Some("parquet") => true,
        _ => {
            return Err(format!(
                "--out '{}': the results file must end in .csv or .parquet",
                args.out.display()
            )
            .into());
        }
    };
    if shard.is_some() && !parquet {
        return Err(format!(
            "--out '{}': a shard is written as Parquet, for `airloop merge`: give --out FILE.parquet",
            args.out.display()
        )
        .into());
    }
    let system = systems::load(&args.system)?;
    let mechanisms = checked_mechanisms(&system, &args.mechanism)?;
    // A sweep varies the templates' working point: a file's own phase list has none to vary.
    let first = mechanisms.first().copied().unwrap_or(Mechanism::Dido);
    let mut base = experiment_of(&system, Program::Template(first), None, None, &args.settings)?;
    base.core_only = args.row.core_only();
    let grid = SweepGrid {
        mechanisms,
        p_high_pa: args.p_high.as_ref().map_or_else(
            || vec![base.p_high_pa],
            |s| s.0.iter().map(|p| p.gauge_pa(base.p_atm_pa)).collect(),
        ),
        dp_pa: args.dp.clone().map(|s| s.0).unwrap_or_else(|| vec![base.dp_pa]),
    };
    let runs = grid.runs().filter(|&n| n as u64 <= args.max_runs).ok_or_else(|| {
        let n = grid.runs().map_or("more than 2^64".to_string(), |n| n.to_string());
        format!(
            "the sweep has {n} runs ({} mechanism(s) × {} p_high × {} Δp for the recirculating ones); at most {} are allowed: use fewer points or raise the limit with --max-runs N",
            grid.mechanisms.len(),
            grid.p_high_pa.len(),
            grid.dp_pa.len(),
            args.max_runs
        )
    })?;
    if runs == 0 {
        return Err("the sweep has no runs: give at least one p_high and one mechanism"
            .to_string()
            .into());
    }
    let all = grid.experiments(&base);
    let identity = grid_identity(&system, &all);
    let selected = match shard {
        Some(s) => airloop_lab::SweepGrid::shard_runs(runs, s.index, s.count)?,
        None => (0..runs).collect(),
    };
    let experiments: Vec<_> = selected.iter().map(|&i| all[i].clone()).collect();
    // Every point checked for its own mechanism (control's one threshold rule, against the
    // system's atmosphere) before the first run starts.
    let given = Given {
        p_high: args.p_high.is_some(),
        p_low: args.settings.p_low.is_some(),
        dp: args.dp.is_some(),
    };
    for e in &experiments {
        check_experiment(&system, e, e.mechanism, given).map_err(|err| {
            format!(
                "{} at p_high = {} kPa, Δp = {} kPa: {err}",
                label(e.mechanism.as_str()),
                kpa(e.p_high_pa),
                kpa(e.dp_pa)
            )
        })?;
    }
    let pool = super::worker_pool(args.jobs)?;
    let bar = super::progress_bar(experiments.len() as u64, "runs, {elapsed} elapsed, ~{eta} left");
    let tick = || bar.inc(1);
    let results = pool.install(|| grid.sweep_runs(&system, &base, &selected, &tick));
    bar.finish_and_clear();
    let mut rows: Vec<ResultRow> = Vec::with_capacity(results.len());
    for (e, r) in experiments.iter().zip(results) {
        rows.push(r.map_err(|err| {
            format!(
                "{} at p_high = {} kPa, Δp = {} kPa: {}",
                label(e.mechanism.as_str()),
                kpa(e.p_high_pa),
                kpa(e.dp_pa),
                super::lab_message(&err)
            )
        })?);
    }
    if parquet {
        let meta = GridMeta {
            identity,
            runs,
            shard: shard.unwrap_or(Shard { index: 1, count: 1 }),
        };
        write_parquet(&args.out, &rows, &meta)?;
    } else {
        write_csv(&args.out, &rows)?;
    }
    let mut written = vec![args.out.clone()];
    // A shard's plots would show a scattered slice: plot the merged table instead.
    if !args.no_plots && shard.is_none() {
        let stem = args
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for (what, fig) in sweep_figures(&system, &rows, base.p_low_pa / 1e3) {
            let path = args.out.with_file_name(format!("{stem}_{what}.{}", args.format.ext()));
            render(&path, &fig)?;
            written.push(path);
        }
    }
    if json {
        super::print_json(&args.system, &rows)?;
        for w in &written {
            eprintln!("wrote {}", w.display());
        }
        return Ok(());
    }
    let unsteady = rows.iter().filter(|r| !r.steady).count();
    println!(
        "{} runs on {} ({} threads), {} s each{}{}",
        rows.len(),
        system.name,
        pool.current_num_threads(),
        units::eng(base.options.duration_s),
        if base.core_only {
            ", core rows (no exergy or Figure S1 columns: --row full adds them)"
        } else {
            ""
        },
        if unsteady > 0 {
            format!("; {unsteady} not steady (left out of the plots, see the note column)")
        } else {
            String::new()
        }
    );
    println!(
        "{:<10} {:>9} {:>7} {:>8} {:>13} {:>7} {:>14}  steady",
        "mechanism", "p_high", "Δp", "f (Hz)", "p_tank (kPa)", "P (W)", "e (mWh/cycle)"
    );
    for r in &rows {
        println!(
            "{:<10} {:>9} {:>7} {:>8} {:>13} {:>7} {:>14}  {}",
            label(&r.mechanism),
            format!("{} kPa", r.p_high_kpa),
            r.dp_kpa.map(|d| format!("{d} kPa")).unwrap_or_else(|| "—".into()),
            num(r.frequency_hz, 3),
            num(r.tank_pressure_kpa, 1),
            num(r.power_w, 2),
            num(r.energy_mwh_per_cycle, 2),
            if r.steady { "yes" } else { "no" }
        );
    }
    for w in &written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

/// The identity of a grid: a CRC-32 of the system and of every run's experiment (working
/// point, mechanism, duration, mode, limits), so that `merge` refuses shards of different
/// sweeps. `Debug` text of f64 is exact (shortest round-trip), so equal grids hash equal.
pub fn grid_identity(system: &airloop_config::System, experiments: &[airloop_lab::Experiment]) -> String {
    let mut h = crc32fast::Hasher::new();
    h.update(format!("{system:?}").as_bytes());
    h.update(format!("{experiments:?}").as_bytes());
    format!("{:08x}", h.finalize())
}

/// What a Parquet results file says about the sweep it belongs to (its key-value metadata).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GridMeta {
    /// [`grid_identity`] of the whole grid.
    pub identity: String,
    /// Runs of the whole grid.
    pub runs: usize,
    /// The slice this file holds (1/1: the whole grid).
    pub shard: Shard,
}

const META_GRID: &str = "airloop.grid";
const META_RUNS: &str = "airloop.grid_runs";
const META_SHARD: &str = "airloop.shard";

/// One column of the results table, in the order and with the names of the CSV header
/// (serde's field names of `ResultRow`; a test holds the two equal).
enum Column {
    F64(Vec<f64>),
    OptF64(Vec<Option<f64>>),
    Bool(Vec<bool>),
    U64(Vec<u64>),
    OptU64(Vec<Option<u64>>),
    Str(Vec<String>),
    OptStr(Vec<Option<String>>),
}

fn columns(rows: &[ResultRow]) -> Vec<(&'static str, Column)> {
    use Column::*;
    macro_rules! col {
        ($kind:ident, $field:ident) => {
            (
                stringify!($field),
                $kind(rows.iter().map(|r| r.$field.clone()).collect()),
            )
        };
    }
    vec![
        col!(Str, mechanism),
        col!(F64, p_high_kpa),
        col!(F64, p_low_kpa),
        col!(OptF64, dp_kpa),
        col!(Bool, steady),
        col!(F64, frequency_hz),
        col!(F64, tank_pressure_kpa),
        col!(F64, valves_on_avg),
        col!(F64, valve_power_w),
        col!(F64, pump_power_w),
        col!(F64, power_w),
        col!(F64, energy_mwh_per_cycle),
        col!(F64, exergy_supplied_mwh_per_cycle),
        col!(F64, exergy_recirculated_mwh_per_cycle),
        col!(F64, exergy_recirculation_delivered_mwh_per_cycle),
        col!(F64, exergy_link_loss_mwh_per_cycle),
        col!(F64, exergy_exhaust_lost_mwh_per_cycle),
        (
            "groups",
            OptU64(rows.iter().map(|r| r.groups.map(|g| g as u64)).collect()),
        ),
        col!(F64, stroke_frequency_hz),
        col!(F64, energy_mwh_per_stroke),
        col!(F64, step_frequency_hz),
        col!(F64, energy_mwh_per_step),
        col!(OptF64, stride_mm),
        col!(OptF64, walk_distance_mm),
        col!(OptF64, walk_speed_mm_per_s),
        col!(OptF64, walk_time_s),
        col!(F64, actuator_volume_ml),
        col!(F64, speed_indicator_ml_per_s),
        col!(F64, window_s),
        col!(U64, cycles),
        col!(OptStr, note),
    ]
}

/// Writes the rows as one Parquet row group, typed columns (f64 bit for bit, absent values as
/// nulls), with the grid's identity in the file's metadata; whole or not at all.
pub fn write_parquet(path: &std::path::Path, rows: &[ResultRow], meta: &GridMeta) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    crate::atomic::write_atomic(path, |tmp| {
        write_parquet_file(tmp, rows, meta).map_err(|e| e.to_string())
    })
    .map_err(|e| format!("results file '{}': {e}", path.display()))?;
    Ok(())
}

fn write_parquet_file(
    path: &std::path::Path,
    rows: &[ResultRow],
    meta: &GridMeta,
) -> std::result::Result<(), parquet::errors::ParquetError> {
    use parquet::basic::{ConvertedType, Repetition, Type as Physical};
    use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
    use parquet::file::metadata::KeyValue;
    use parquet::file::properties::WriterProperties;
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::types::Type;
    use std::sync::Arc;
    let cols = columns(rows);
    let fields = cols
        .iter()
        .map(|(name, c)| {
            let (physical, optional) = match c {
                Column::F64(_) => (Physical::DOUBLE, false),
                Column::OptF64(_) => (Physical::DOUBLE, true),
                Column::Bool(_) => (Physical::BOOLEAN, false),
                Column::U64(_) => (Physical::INT64, false),
                Column::OptU64(_) => (Physical::INT64, true),
                Column::Str(_) => (Physical::BYTE_ARRAY, false),
                Column::OptStr(_) => (Physical::BYTE_ARRAY, true),
            };
            let mut b = Type::primitive_type_builder(name, physical).with_repetition(if optional {
                Repetition::OPTIONAL
            } else {
                Repetition::REQUIRED
            });
            if physical == Physical::BYTE_ARRAY {
                b = b.with_converted_type(ConvertedType::UTF8);
            }
            b.build().map(Arc::new)
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let schema = Arc::new(Type::group_type_builder("sweep").with_fields(fields).build()?);
    let kv = |k: &str, v: String| KeyValue::new(k.to_string(), v);
    let props = Arc::new(
        WriterProperties::builder()
            .set_compression(parquet::basic::Compression::SNAPPY)
            .set_key_value_metadata(Some(vec![
                kv(META_GRID, meta.identity.clone()),
                kv(META_RUNS, meta.runs.to_string()),
                kv(META_SHARD, format!("{}/{}", meta.shard.index, meta.shard.count)),
            ]))
            .build(),
    );
    let file = std::fs::File::create(path).map_err(|e| parquet::errors::ParquetError::External(Box::new(e)))?;
    let mut writer = SerializedFileWriter::new(file, schema, props)?;
    let mut group = writer.next_row_group()?;
    fn split<T: Clone>(v: &[Option<T>]) -> (Vec<T>, Vec<i16>) {
        (
            v.iter().flatten().cloned().collect(),
            v.iter().map(|x| i16::from(x.is_some())).collect(),
        )
    }
    let bytes = |v: &[String]| v.iter().map(|s| ByteArray::from(s.as_str())).collect::<Vec<_>>();
    for (_, c) in &cols {
        let mut col = group
            .next_column()?
            .ok_or_else(|| parquet::errors::ParquetError::General("column count".into()))?;
        match c {
            Column::F64(x) => col.typed::<DoubleType>().write_batch(x, None, None).map(drop)?,
            Column::OptF64(x) => {
                let (v, d) = split(x);
                col.typed::<DoubleType>().write_batch(&v, Some(&d), None).map(drop)?
            }
            Column::Bool(x) => col.typed::<BoolType>().write_batch(x, None, None).map(drop)?,
            Column::U64(x) => {
                let v: Vec<i64> = x.iter().map(|&n| n as i64).collect();
                col.typed::<Int64Type>().write_batch(&v, None, None).map(drop)?
            }
            Column::OptU64(x) => {
                let (v, d) = split(x);
                let v: Vec<i64> = v.iter().map(|&n| n as i64).collect();
                col.typed::<Int64Type>().write_batch(&v, Some(&d), None).map(drop)?
            }
            Column::Str(x) => col
                .typed::<ByteArrayType>()
                .write_batch(&bytes(x), None, None)
                .map(drop)?,
            Column::OptStr(x) => {
                let (v, d) = split(x);
                col.typed::<ByteArrayType>()
                    .write_batch(&bytes(&v), Some(&d), None)
                    .map(drop)?
            }
        }
        col.close()?;
    }
    group.close()?;
    writer.close()?;
    Ok(())
}

/// Reads a results file [`write_parquet`] wrote: its rows and its grid metadata. Errors name
/// the file and, for a column of the wrong type, the column and row.
pub fn read_parquet(path: &std::path::Path) -> Result<(Vec<ResultRow>, GridMeta)> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let name = path.display();
    let fail = |e: String| format!("'{name}': {e}");
    let file = std::fs::File::open(path).map_err(|e| fail(format!("cannot open: {e}")))?;
    let reader = SerializedFileReader::new(file).map_err(|e| fail(format!("not a Parquet file: {e}")))?;
    let fm = reader.metadata().file_metadata();
    let value = |key: &str| {
        fm.key_value_metadata()
            .and_then(|kvs| kvs.iter().find(|kv| kv.key == key))
            .and_then(|kv| kv.value.clone())
            .ok_or_else(|| {
                fail(format!(
                    "no '{key}' in its metadata: not a results file of `airloop sweep --out FILE.parquet`"
                ))
            })
    };
    let identity = value(META_GRID)?;
    let runs_text = value(META_RUNS)?;
    let runs = runs_text
        .parse::<usize>()
        .map_err(|_| fail(format!("{META_RUNS} = '{runs_text}' is not a whole number")))?;
    let shard_text = value(META_SHARD)?;
    let shard = shard_of(Some(&shard_text), |_| None)
        .map_err(|e| fail(format!("metadata {META_SHARD}: {e}")))?
        .ok_or_else(|| fail(format!("metadata {META_SHARD} is empty")))?;
    let expected: Vec<&str> = columns(&[]).iter().map(|(n, _)| *n).collect();
    let names: Vec<&str> = fm.schema_descr().columns().iter().map(|c| c.name()).collect();
    if names != expected {
        return Err(fail(format!(
            "its columns ({}) are not those of this airloop's results ({}): written by another version?",
            names.join(", "),
            expected.join(", ")
        ))
        .into());
    }
    let mut rows = Vec::new();
    for (i, row) in reader.get_row_iter(None).map_err(|e| fail(e.to_string()))?.enumerate() {
        let row = row.map_err(|e| fail(e.to_string()))?;
        let fields: Vec<&Field> = row.get_column_iter().map(|(_, f)| f).collect();
        let bad = |j: usize| {
            fail(format!(
                "row {}, column {}: unexpected value {}",
                i + 1,
                expected[j],
                fields[j]
            ))
        };
        let f = |j: usize| match fields[j] {
            Field::Double(x) => Ok(*x),
            _ => Err(bad(j)),
        };
        let of = |j: usize| match fields[j] {
            Field::Double(x) => Ok(Some(*x)),
            Field::Null => Ok(None),
            _ => Err(bad(j)),
        };
        let ou = |j: usize| match fields[j] {
            Field::Long(x) => usize::try_from(*x).map(Some).map_err(|_| bad(j)),
            Field::Null => Ok(None),
            _ => Err(bad(j)),
        };
        let os = |j: usize| match fields[j] {
            Field::Str(s) => Ok(Some(s.clone())),
            Field::Null => Ok(None),
            _ => Err(bad(j)),
        };
        let r = ResultRow {
            mechanism: os(0)?.ok_or_else(|| bad(0))?,
            p_high_kpa: f(1)?,
            p_low_kpa: f(2)?,
            dp_kpa: of(3)?,
            steady: match fields[4] {
                Field::Bool(b) => *b,
                _ => return Err(bad(4).into()),
            },
            frequency_hz: f(5)?,
            tank_pressure_kpa: f(6)?,
            valves_on_avg: f(7)?,
            valve_power_w: f(8)?,
            pump_power_w: f(9)?,
            power_w: f(10)?,
            energy_mwh_per_cycle: f(11)?,
            exergy_supplied_mwh_per_cycle: f(12)?,
            exergy_recirculated_mwh_per_cycle: f(13)?,
            exergy_recirculation_delivered_mwh_per_cycle: f(14)?,
            exergy_link_loss_mwh_per_cycle: f(15)?,
            exergy_exhaust_lost_mwh_per_cycle: f(16)?,
            groups: ou(17)?,
            stroke_frequency_hz: f(18)?,
            energy_mwh_per_stroke: f(19)?,
            step_frequency_hz: f(20)?,
            energy_mwh_per_step: f(21)?,
            stride_mm: of(22)?,
            walk_distance_mm: of(23)?,
            walk_speed_mm_per_s: of(24)?,
            walk_time_s: of(25)?,
            actuator_volume_ml: f(26)?,
            speed_indicator_ml_per_s: f(27)?,
            window_s: f(28)?,
            cycles: match fields[29] {
                Field::Long(x) => u64::try_from(*x).map_err(|_| bad(29))?,
                _ => return Err(bad(29).into()),
            },
            note: os(30)?,
        };
        rows.push(r);
    }
    Ok((rows, GridMeta { identity, runs, shard }))
}

pub fn write_csv(path: &std::path::Path, rows: &[ResultRow]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    crate::atomic::write_atomic(path, |tmp| {
        let mut w = csv::Writer::from_path(tmp).map_err(|e| e.to_string())?;
        for r in rows {
            w.serialize(r).map_err(|e| e.to_string())?;
        }
        w.flush().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("results file '{}': {e}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parquet_columns_are_the_csv_header() {
        let mut w = csv::Writer::from_writer(vec![]);
        w.serialize(ResultRow::default()).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let names: Vec<&str> = columns(&[]).iter().map(|(n, _)| *n).collect();
        assert_eq!(names, header);
    }

    #[test]
    fn shard_numbers_come_from_the_option_or_slurm_and_bad_ones_name_their_source() {
        let none = |_: &str| None;
        assert_eq!(shard_of(Some("2/3"), none).unwrap(), Some(Shard { index: 2, count: 3 }));
        assert_eq!(shard_of(None, none).unwrap(), None);
        let slurm = |k: &str| Some(if k == "SLURM_ARRAY_TASK_ID" { "3" } else { "4" }.to_string());
        assert_eq!(shard_of(None, slurm).unwrap(), Some(Shard { index: 3, count: 4 }));
        for (bad, says) in [
            ("0/3", "I = 0"),
            ("4/3", "I = 4"),
            ("a/b", "'a'"),
            ("3", "give I/N"),
            ("1/0", "N = 0"),
        ] {
            let e = shard_of(Some(bad), slurm).unwrap_err().to_string();
            assert!(e.contains(&format!("--shard {bad}")) && e.contains(says), "{bad}: {e}");
        }
        let zero = |k: &str| Some(if k == "SLURM_ARRAY_TASK_ID" { "0" } else { "4" }.to_string());
        let e = shard_of(None, zero).unwrap_err().to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID=0"), "{e}");
    }
}
