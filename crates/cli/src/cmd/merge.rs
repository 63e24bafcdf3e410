//! `airloop merge SHARDS... -o FILE`: the Parquet slices of `airloop sweep --shard I/N` joined
//! into the table one `airloop sweep` of the whole grid writes.

use std::path::PathBuf;

use airloop_lab::{ResultRow, SweepGrid};
use clap::Args;

use super::Result;
use super::sweep::{GridMeta, Shard, read_parquet, write_csv, write_parquet};

const EXAMPLES: &str = "\
Examples:
  airloop merge results/*.parquet -o all.csv
  airloop merge results/*.parquet -o all.parquet

Every slice 1..N of one grid must be given once: files of another sweep (other system, points,
mechanisms, duration or limits), a slice given twice and a missing slice are refused.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct MergeArgs {
    /// The shard files (`airloop sweep --shard I/N --out FILE.parquet`), in any order
    #[arg(required = true, value_name = "SHARD.parquet")]
    pub files: Vec<PathBuf>,
    /// The merged table: .csv (as `airloop sweep --out FILE.csv` writes it) or .parquet
    #[arg(long, short = 'o', value_name = "FILE.csv|FILE.parquet")]
    pub out: PathBuf,
}

pub fn run(args: &MergeArgs) -> Result<()> {
    let parquet = match args.out.extension().and_then(|e| e.to_str()) {
        Some("csv") => false,
        Some("parquet") => true,
        _ => {
            return Err(format!(
                "--out '{}': the merged file must end in .csv or .parquet",
                args.out.display()
            )
            .into());
        }
    };
    let mut shards: Vec<(PathBuf, Vec<ResultRow>, GridMeta)> = Vec::with_capacity(args.files.len());
    for f in &args.files {
        let (rows, meta) = read_parquet(f)?;
        shards.push((f.clone(), rows, meta));
    }
    let (rows, meta) = merge(&shards)?;
    if parquet {
        write_parquet(&args.out, &rows, &meta)?;
    } else {
        write_csv(&args.out, &rows)?;
    }
    println!(
        "merged {} shard(s), {} runs, into {}",
        shards.len(),
        rows.len(),
        args.out.display()
    );
    Ok(())
}

/// The rows of the whole grid in its order, from shards that must be every slice of one grid
/// exactly once, each with the rows its slice has.
fn merge(shards: &[(PathBuf, Vec<ResultRow>, GridMeta)]) -> Result<(Vec<ResultRow>, GridMeta)> {
    let Some((first_path, _, first)) = shards.first() else {
        return Err("give at least one shard file".to_string().into());
    };
    let count = first.shard.count;
    let mut by_index: Vec<Option<&PathBuf>> = vec![None; count];
    let mut out: Vec<Option<ResultRow>> = vec![None; first.runs];
    for (path, rows, meta) in shards {
        if meta.identity != first.identity || meta.runs != first.runs {
            return Err(format!(
                "'{}' is a shard of another sweep than '{}' (grid {} of {} runs, not {} of {}): merge only the shards of one `airloop sweep` command",
                path.display(),
                first_path.display(),
                meta.identity,
                meta.runs,
                first.identity,
                first.runs
            )
            .into());
        }
        if meta.shard.count != count {
            return Err(format!(
                "'{}' is shard {}/{}, but '{}' is one of {count}: the shards of one sweep share N",
                path.display(),
                meta.shard.index,
                meta.shard.count,
                first_path.display()
            )
            .into());
        }
        let Shard { index, .. } = meta.shard;
        if let Some(other) = by_index[index - 1] {
            return Err(format!(
                "'{}' and '{}' are both shard {index}/{count}: give each slice once",
                other.display(),
                path.display()
            )
            .into());
        }
        by_index[index - 1] = Some(path);
        let slots = SweepGrid::shard_runs(first.runs, index, count)?;
        if slots.len() != rows.len() {
            return Err(format!(
                "'{}' (shard {index}/{count}) has {} rows; its slice of the {}-run grid has {}",
                path.display(),
                rows.len(),
                first.runs,
                slots.len()
            )
            .into());
        }
        for (slot, row) in slots.into_iter().zip(rows) {
            out[slot] = Some(row.clone());
        }
    }
    let missing: Vec<String> = (1..=count)
        .filter(|i| by_index[i - 1].is_none())
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "shard(s) {} missing: the merged table would lack their runs; give every slice 1..{count}",
            missing.join(", ")
        )
        .into());
    }
    // Every slot is filled: the slices partition the grid and each has its full length.
    let rows: Vec<ResultRow> = out.into_iter().flatten().collect();
    let meta = GridMeta {
        shard: Shard { index: 1, count: 1 },
        ..first.clone()
    };
    Ok((rows, meta))
}
