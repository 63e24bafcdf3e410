//! `airloop sweep --shard I/N` and `airloop merge` (issue 10, Slurm job arrays): the shards of
//! a grid, merged, are the table one single-machine sweep writes, row for row and digit for
//! digit; bad shard numbers and shard sets that do not make one grid are refused by name.

mod common;
use common::*;

use std::path::Path;
use std::process::{Command, Output};

/// 2 DIDO + 2 × 3 IEAR = 8 runs: 3 shards of 3, 3 and 2 rows, so an off-by-one in the slices
/// or in the interleaving on merge shows. 5 s runs keep the test short; the rows need not be
/// steady to be equal.
const GRID: [&str; 10] = [
    "sweep",
    "double_bellows",
    "--p-high",
    "60kPa,80kPa",
    "--dp",
    "5kPa,10kPa,15kPa",
    "--mechanism",
    "dido,iear",
    "--duration",
    "5s",
];

/// The binary without Slurm's variables (a test run inside a Slurm job must not shard).
fn airloop_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_airloop"));
    c.args(args)
        .current_dir(dir)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the airloop binary starts")
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(&o));
    o
}

fn sweep(dir: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut args: Vec<&str> = GRID.to_vec();
    args.extend_from_slice(extra);
    airloop_env(dir, &args, env)
}

fn refused(o: &Output, names: &[&str]) {
    assert!(!o.status.success(), "should fail: {}", stdout(o));
    let e = stderr(o);
    for n in names {
        assert!(e.contains(n), "does not name {n}: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn three_shards_merged_are_the_single_machine_table_row_for_row() {
    let d = scratch("shards", "equal");
    ok(sweep(&d, &["--no-plots", "--out", "whole.csv"], &[]));
    for i in 1..=3 {
        ok(sweep(
            &d,
            &["--shard", &format!("{i}/3"), "--out", &format!("s{i}.parquet")],
            &[],
        ));
    }
    // Given out of order: merge orders by the grid, not by the command line.
    ok(airloop_env(
        &d,
        &["merge", "s3.parquet", "s1.parquet", "s2.parquet", "-o", "all.csv"],
        &[],
    ));
    let whole = std::fs::read_to_string(d.join("whole.csv")).unwrap();
    let merged = std::fs::read_to_string(d.join("all.csv")).unwrap();
    assert_eq!(whole.lines().count(), 1 + 8, "header + 8 runs: {whole}");
    for (k, (a, b)) in whole.lines().zip(merged.lines()).enumerate() {
        assert_eq!(a, b, "line {k} differs");
    }
    assert_eq!(whole, merged);
    // Through a merged Parquet file (every f64 stored as its bits) and back: still the same.
    ok(airloop_env(
        &d,
        &["merge", "s1.parquet", "s2.parquet", "s3.parquet", "-o", "all.parquet"],
        &[],
    ));
    ok(airloop_env(&d, &["merge", "all.parquet", "-o", "again.csv"], &[]));
    assert_eq!(std::fs::read_to_string(d.join("again.csv")).unwrap(), whole);
}

#[test]
fn the_slurm_array_variables_pick_the_shard_when_the_option_is_absent() {
    let d = scratch("shards", "slurm");
    ok(sweep(&d, &["--shard", "2/3", "--out", "opt.parquet"], &[]));
    ok(sweep(
        &d,
        &["--out", "env.parquet"],
        &[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "3")],
    ));
    assert_eq!(
        std::fs::read(d.join("opt.parquet")).unwrap(),
        std::fs::read(d.join("env.parquet")).unwrap()
    );
    // An array numbered from 0 is refused, naming the variable, not silently shifted.
    refused(
        &sweep(
            &d,
            &["--out", "bad.parquet"],
            &[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")],
        ),
        &["SLURM_ARRAY_TASK_ID=0", "--array=1-N"],
    );
}

#[test]
fn bad_shard_numbers_are_refused_naming_the_option() {
    let d = scratch("shards", "bad");
    for (bad, says) in [("0/3", "I = 0"), ("4/3", "I = 4"), ("a/b", "'a'"), ("2", "I/N")] {
        refused(
            &sweep(&d, &["--shard", bad, "--out", "x.parquet"], &[]),
            &[&format!("--shard {bad}"), says],
        );
    }
    refused(
        &sweep(&d, &["--shard", "1/3", "--out", "x.csv"], &[]),
        &["--out", ".parquet"],
    );
    assert!(!d.join("x.parquet").exists() && !d.join("x.csv").exists());
}

#[test]
fn merge_refuses_missing_overlapping_and_foreign_shards_naming_the_file() {
    let d = scratch("shards", "merge");
    for i in 1..=3 {
        ok(sweep(
            &d,
            &["--shard", &format!("{i}/3"), "--out", &format!("s{i}.parquet")],
            &[],
        ));
    }
    refused(
        &airloop_env(&d, &["merge", "s1.parquet", "s3.parquet", "-o", "m.csv"], &[]),
        &["2/3", "missing"],
    );
    refused(
        &airloop_env(
            &d,
            &[
                "merge",
                "s1.parquet",
                "s2.parquet",
                "s2.parquet",
                "s3.parquet",
                "-o",
                "m.csv",
            ],
            &[],
        ),
        &["s2.parquet", "both shard 2/3"],
    );
    // The same points over a longer run: another grid, whose rows must not be mixed in.
    let mut longer: Vec<&str> = GRID.to_vec();
    longer[9] = "6s";
    longer.extend_from_slice(&["--shard", "3/3", "--out", "other.parquet"]);
    ok(airloop_env(&d, &longer, &[]));
    refused(
        &airloop_env(
            &d,
            &["merge", "s1.parquet", "s2.parquet", "other.parquet", "-o", "m.csv"],
            &[],
        ),
        &["other.parquet", "another sweep"],
    );
    ok(sweep(&d, &["--shard", "1/2", "--out", "half.parquet"], &[]));
    refused(
        &airloop_env(&d, &["merge", "s1.parquet", "half.parquet", "-o", "m.csv"], &[]),
        &["half.parquet", "1/2"],
    );
    std::fs::write(d.join("not.parquet"), "t_s,p\n").unwrap();
    refused(
        &airloop_env(&d, &["merge", "not.parquet", "-o", "m.csv"], &[]),
        &["not.parquet", "not a Parquet file"],
    );
    refused(
        &airloop_env(&d, &["merge", "s1.parquet", "-o", "m.txt"], &[]),
        &["--out", ".csv or .parquet"],
    );
    assert!(!d.join("m.csv").exists());
}

#[test]
fn more_tasks_than_runs_leave_empty_slices_that_merge_to_the_whole_table() {
    let d = scratch("shards", "empty");
    let grid = [
        "sweep",
        "double_bellows",
        "--p-high",
        "60kPa,80kPa",
        "--mechanism",
        "dido",
        "--duration",
        "5s",
    ];
    let with = |extra: &[&str]| {
        let mut a: Vec<&str> = grid.to_vec();
        a.extend_from_slice(extra);
        ok(airloop_env(&d, &a, &[]))
    };
    with(&["--no-plots", "--out", "whole.csv"]);
    for i in 1..=3 {
        with(&["--shard", &format!("{i}/3"), "--out", &format!("s{i}.parquet")]);
    }
    ok(airloop_env(
        &d,
        &["merge", "s1.parquet", "s2.parquet", "s3.parquet", "-o", "all.csv"],
        &[],
    ));
    assert_eq!(
        std::fs::read_to_string(d.join("all.csv")).unwrap(),
        std::fs::read_to_string(d.join("whole.csv")).unwrap()
    );
}

/// `--row core` (issue 13): the same table as a full sweep, field for field, except that the
/// exergy and Figure S1 columns are NaN (not computed, never a stand-in number); its shards
/// are of another sweep than a full one's, so merge does not mix the two.
#[test]
fn a_core_sweep_is_the_full_table_less_its_extension_columns_and_merges_only_with_its_own() {
    let d = scratch("shards", "core");
    ok(sweep(&d, &["--no-plots", "--out", "full.csv"], &[]));
    let text = ok(sweep(&d, &["--no-plots", "--row", "core", "--out", "core.csv"], &[]));
    assert!(stdout(&text).contains("core rows"), "{}", stdout(&text));
    let read = |name: &str| {
        let mut r = csv::Reader::from_path(d.join(name)).unwrap();
        let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        let rows: Vec<Vec<String>> = r
            .records()
            .map(|x| x.unwrap().iter().map(String::from).collect())
            .collect();
        (header, rows)
    };
    let (header, full) = read("full.csv");
    let (core_header, core) = read("core.csv");
    assert_eq!(header, core_header);
    assert_eq!((full.len(), core.len()), (8, 8));
    let extension = |k: &str| k.starts_with("exergy_") || k == "actuator_volume_ml" || k == "speed_indicator_ml_per_s";
    assert_eq!(header.iter().filter(|k| extension(k)).count(), 7);
    for (a, b) in full.iter().zip(&core) {
        for (k, (x, y)) in header.iter().zip(a.iter().zip(b)) {
            if extension(k) {
                assert_eq!(y, "NaN", "{k}");
                assert_ne!(x, "NaN", "{k}: the full row has it");
            } else {
                assert_eq!(x, y, "{k}: a core row's field is the full row's to the digit");
            }
        }
    }
    for i in 1..=2 {
        ok(sweep(
            &d,
            &[
                "--row",
                "core",
                "--shard",
                &format!("{i}/2"),
                "--out",
                &format!("c{i}.parquet"),
            ],
            &[],
        ));
    }
    ok(sweep(&d, &["--shard", "2/2", "--out", "f2.parquet"], &[]));
    refused(
        &airloop_env(&d, &["merge", "c1.parquet", "f2.parquet", "-o", "m.csv"], &[]),
        &["f2.parquet", "another sweep"],
    );
    ok(airloop_env(
        &d,
        &["merge", "c1.parquet", "c2.parquet", "-o", "m.csv"],
        &[],
    ));
    assert_eq!(
        std::fs::read_to_string(d.join("m.csv")).unwrap(),
        std::fs::read_to_string(d.join("core.csv")).unwrap()
    );
}
