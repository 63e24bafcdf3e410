//! `airloop uncertainty SYSTEM --from CALIBRATION.json | --vary PATH=normal(M,S) --samples N`:
//! parameter uncertainty propagated to f, p_tank, P and e per mechanism, as mean ± σ and
//! percentiles, and whether the mechanisms differ (`airloop_lab::study::uncertainty`).

use std::path::PathBuf;

use airloop_control::Mechanism;
use airloop_fit::{FreeParam, set_param};
use airloop_lab::ResultRow;
use airloop_lab::study::Prior;
use airloop_lab::study::uncertainty::{Gaussian, Paired, Summary, Welch, paired, summarize, welch};
use clap::Args;
use serde_json::json;

use super::study::{self, Ran, Study, StudyRunArgs, point_text, space_of};
use super::{Result, checked_mechanisms, label, parse_mechanism};
use crate::units;

const EXAMPLES: &str = "\
Examples:
  airloop --json calibrate double_bellows --log measured.csv --free valve_c:inlet1,pump_free_flow > cal.json
  airloop uncertainty double_bellows --from cal.json --samples 200
  airloop uncertainty double_bellows --vary solenoid.tau_on=normal(0.2s,0.02s) --vary tank.volume=normal(1L,0.05L) --samples 100 --duration 30s

--from reads the JSON `airloop --json calibrate` writes: each fitted parameter's value and
standard uncertainty and the correlation of the fit. The fit works in ln x, so each draw is
log-normal around the fitted value with that correlation (x = exp(ln v + (L z)_i), L the
Cholesky factor of the covariance of ln x, σ(ln x) = uncertainty / value). The parameters are
set on the resolved network exactly as calibrate sets them (airloop_fit::set_param):
  valve_c:PASSAGE    C of that passage's ISO 6358 law (the file's [flow_law.<law>] C, for that
                     passage only, even when the file shares the law among passages); a separate
                     reverse law keeps its ratio
  pump_free_flow     [pump] flow.free_flow
  tank_volume:NODE   [[node]] NODE volume
  valve_tau:VALVE    τ_ON of that valve (its [valve_type] tau_on, for that valve only); τ_OFF
                     keeps its ratio
--vary PATH=normal(MEAN,SD) adds independent normal parameters by system-file path.

Draws are independent (seeded Monte Carlo). Every draw runs every mechanism, so mechanisms are
compared paired over the same draws: the mean difference with its 95 % t interval and the
paired t-test. The paper's form is given too: each mechanism as --repeats runs reported as
mean ± σ (the propagated σ), compared by Welch's t-test. A failed or unsteady run is counted
and left out (from the pairs too), never silently.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct UncertaintyArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// A calibration's JSON (`airloop --json calibrate ...`): its parameters, uncertainties and correlation
    #[arg(long, value_name = "CALIBRATION.json")]
    pub from: Option<PathBuf>,
    /// An uncertain parameter, PATH=normal(MEAN,SD) (repeat for each)
    #[arg(long = "vary", value_name = "PATH=normal(MEAN,SD)")]
    pub vary: Vec<String>,
    /// Number of draws
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = clap::value_parser!(u64).range(2..))]
    pub samples: u64,
    /// Mechanisms, comma-separated; the first is the reference of the comparisons
    #[arg(long, value_delimiter = ',', value_parser = parse_mechanism, default_value = "dido,iear")]
    pub mechanism: Vec<Mechanism>,
    /// Runs per mechanism of the paper's form (mean ± σ of n repeats) for the Welch test
    #[arg(long, value_name = "N", default_value_t = 7, value_parser = clap::value_parser!(u64).range(2..1000))]
    pub repeats: u64,
    /// Seed of the draws
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub run: StudyRunArgs,
    /// Largest number of runs (draws × mechanisms), checked before any starts
    #[arg(long, value_name = "N", default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_runs: u64,
}

/// Largest calibration JSON read: a calibration of a few parameters is a few kB.
const MAX_JSON_BYTES: u64 = 16 << 20;

/// An indicator of a run: (name, unit, its value in a row).
type Output = (&'static str, &'static str, fn(&ResultRow) -> f64);

/// The indicators propagated.
const OUTPUTS: [Output; 4] = [
    ("f", "Hz", |r| r.frequency_hz),
    ("p_tank", "kPa", |r| r.tank_pressure_kpa),
    ("P", "W", |r| r.power_w),
    ("e", "mWh/cycle", |r| r.energy_mwh_per_cycle),
];

/// A calibration as `airloop --json calibrate` writes it: the system it calibrated, each
/// parameter with its fitted value and the SD of ln x, and the row-major correlation.
#[derive(Debug)]
struct Calibration {
    system: String,
    params: Vec<(FreeParam, f64, f64)>,
    correlation: Vec<f64>,
}

/// The calibration JSON at `path`, checked field by field.
fn read_calibration(path: &std::path::Path) -> Result<Calibration> {
    let at = |e: String| format!("--from '{}': {e}", path.display());
    let meta = std::fs::metadata(path).map_err(|e| at(format!("cannot read: {e}")))?;
    if !meta.is_file() || meta.len() > MAX_JSON_BYTES {
        return Err(at(format!("not a file of at most {MAX_JSON_BYTES} bytes")).into());
    }
    let text = std::fs::read_to_string(path).map_err(|e| at(format!("cannot read: {e}")))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| at(format!("not JSON: {e}")))?;
    let system = v.get("system").and_then(|s| s.as_str()).unwrap_or("").to_string();
    let params = v
        .get("params")
        .and_then(|p| p.as_array())
        .ok_or_else(|| at("no \"params\" list: give the JSON of `airloop --json calibrate`".into()))?;
    if params.is_empty() {
        return Err(at("\"params\" is empty".into()).into());
    }
    let mut out = Vec::new();
    for (i, p) in params.iter().enumerate() {
        let field = |k: &str| -> Result<f64> {
            p.get(k)
                .and_then(|x| x.as_f64())
                .ok_or_else(|| at(format!("params[{i}].{k}: missing or not a number")).into())
        };
        let name = p
            .get("param")
            .and_then(|x| x.as_str())
            .ok_or_else(|| at(format!("params[{i}].param: missing")))?;
        let param = FreeParam::parse(name).map_err(|e| at(format!("params[{i}].param: {e}")))?;
        let value = field("value_si")?;
        let sd = field("std_uncertainty_si")?;
        if !(value > 0.0 && value.is_finite()) {
            return Err(at(format!(
                "params[{i}] ({name}).value_si = {value}: must be positive (a fit in ln x)"
            ))
            .into());
        }
        if !(sd > 0.0 && sd.is_finite()) {
            return Err(at(format!(
                "params[{i}] ({name}).std_uncertainty_si = {sd}: must be positive; a parameter the fit pinned has no spread to propagate"
            ))
            .into());
        }
        out.push((param, value, sd / value));
    }
    let n = out.len();
    let corr: Vec<f64> = match v.get("correlation").and_then(|c| c.as_array()) {
        Some(c) => c
            .iter()
            .enumerate()
            .map(|(k, x)| {
                x.as_f64()
                    .filter(|x| x.is_finite() && x.abs() <= 1.0 + 1e-9)
                    .ok_or_else(|| at(format!("correlation[{k}] = {x}: must be a number in [−1, 1]")))
            })
            .collect::<std::result::Result<_, _>>()?,
        None if n == 1 => vec![1.0],
        None => return Err(at("no \"correlation\" for several parameters".into()).into()),
    };
    if corr.len() != n * n {
        return Err(at(format!(
            "correlation has {} values for {n} parameters ({} expected, row-major)",
            corr.len(),
            n * n
        ))
        .into());
    }
    Ok(Calibration {
        system,
        params: out,
        correlation: corr,
    })
}

pub fn run(args: &UncertaintyArgs, json: bool) -> Result<()> {
    if args.from.is_none() && args.vary.is_empty() {
        return Err(
            "give the uncertain parameters: --from CALIBRATION.json and/or --vary PATH=normal(MEAN,SD)"
                .to_string()
                .into(),
        );
    }
    let (mut space, system) = space_of(&args.system)?;
    let mechanisms = checked_mechanisms(&system, &args.mechanism)?;
    for spec in &args.vary {
        let p = space.add(spec).map_err(|e| e.to_string())?;
        if !matches!(p.prior, Prior::Normal { .. }) {
            return Err(format!(
                "--vary {spec}: an uncertainty is normal(MEAN,SD), e.g. {}=normal(0.2s,0.02s)",
                p.name
            )
            .into());
        }
    }
    let mut names: Vec<String> = Vec::new();
    let mut mean: Vec<f64> = Vec::new();
    let mut sd: Vec<f64> = Vec::new();
    let mut log: Vec<bool> = Vec::new();
    let mut calibrated: Vec<FreeParam> = Vec::new();
    let mut corr = Vec::new();
    if let Some(path) = &args.from {
        let Calibration {
            system: of,
            params,
            correlation: c,
        } = read_calibration(path)?;
        if !of.is_empty() && of != system.name {
            eprintln!(
                "warning: {} is a calibration of '{of}', applied here to '{}'",
                path.display(),
                system.name
            );
        }
        for (p, value, sd_ln) in params {
            let mut probe = system.network.clone();
            set_param(&mut probe, &p, value)
                .map_err(|e| format!("--from {}: {}: {e}", path.display(), p.spelling()))?;
            names.push(p.spelling());
            mean.push(value.ln());
            sd.push(sd_ln);
            log.push(true);
            calibrated.push(p);
        }
        corr = c;
    }
    let nc = calibrated.len();
    for p in &space.params {
        if let Prior::Normal { mean: m, sd: s } = p.prior {
            names.push(p.name.clone());
            mean.push(m);
            sd.push(s);
            log.push(false);
        }
    }
    let d = names.len();
    let mut cov = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            let r = if i < nc && j < nc {
                corr[i * nc + j]
            } else if i == j {
                1.0
            } else {
                0.0
            };
            cov[i * d + j] = r * sd[i] * sd[j];
        }
    }
    let gauss = Gaussian::new(mean, &cov, log, &names)?;
    let n = usize::try_from(args.samples).map_err(|_| "--samples is too large".to_string())?;
    let runs_needed = n.checked_mul(mechanisms.len());
    study::check_runs(
        runs_needed,
        args.max_runs,
        &format!("{n} draws × {} mechanisms", mechanisms.len()),
    )?;
    let draws = gauss.draw(n, args.seed);
    let system_at = |x: &[f64]| -> std::result::Result<airloop_config::System, String> {
        let mut s = space.system_at(&x[nc..]).map_err(|e| e.to_string())?;
        for (p, &v) in calibrated.iter().zip(x) {
            set_param(&mut s.network, p, v).map_err(|e| format!("{}: {e}", p.spelling()))?;
        }
        Ok(s)
    };
    let Ran {
        outcomes,
        duration_s: duration,
        seconds,
    } = Study {
        what: "uncertainty",
        noun: "draws",
        system: &system,
        mechanisms: &mechanisms,
        run: args.run,
    }
    .run(&draws, system_at)?;
    // values[m][k][draw]: NaN where the draw failed for that mechanism.
    let mut values = vec![vec![vec![f64::NAN; n]; OUTPUTS.len()]; mechanisms.len()];
    let mut failed: Vec<(usize, String)> = Vec::new();
    for (j, o) in outcomes.iter().enumerate() {
        match o {
            Err(e) => failed.push((j, e.clone())),
            Ok(rows) => {
                for (m, row) in rows.iter().enumerate() {
                    if !row.steady {
                        failed.push((j, study::unsteady_reason(row)));
                        continue;
                    }
                    for (k, (_, _, get)) in OUTPUTS.iter().enumerate() {
                        values[m][k][j] = get(row);
                    }
                }
            }
        }
    }
    let summaries: Vec<Vec<Option<Summary>>> = values
        .iter()
        .map(|per| per.iter().map(|x| summarize(x)).collect())
        .collect();
    let repeats = args.repeats as usize;
    // Each mechanism against the first, output by output.
    let comparisons: Vec<(usize, usize, Option<Paired>, Option<Welch>)> = (1..mechanisms.len())
        .flat_map(|m| (0..OUTPUTS.len()).map(move |k| (m, k)))
        .map(|(m, k)| {
            let pr = paired(&values[0][k], &values[m][k]);
            let w = match (summaries[0][k], summaries[m][k]) {
                (Some(a), Some(b)) => welch(a.mean, a.sd, b.mean, b.sd, repeats),
                _ => None,
            };
            (m, k, pr, w)
        })
        .collect();
    let warn = || {
        if !failed.is_empty() {
            let draws_failed = {
                let mut j: Vec<usize> = failed.iter().map(|f| f.0).collect();
                j.dedup();
                j.len()
            };
            eprintln!(
                "warning: {draws_failed} of {n} draws had a failed or unsteady run, left out of its mechanism's numbers and of the pairs:"
            );
            for (reason, count, j) in study::group_failures(failed.iter().map(|(j, e)| (*j, e.as_str()))) {
                eprintln!(
                    "  {count} × {reason} (e.g. draw {j}: {})",
                    draw_text(&names, &draws[j], &space, nc)
                );
            }
        }
    };
    let ref_label = label(mechanisms[0].as_str());
    if json {
        let per: Vec<_> = mechanisms
            .iter()
            .enumerate()
            .map(|(m, mech)| {
                let o: serde_json::Map<String, serde_json::Value> = OUTPUTS
                    .iter()
                    .enumerate()
                    .map(|(k, (name, unit, _))| (name.to_string(), json!({"unit": unit, "summary": summaries[m][k]})))
                    .collect();
                json!({"mechanism": mech.as_str(), "outputs": o})
            })
            .collect();
        let cmp: Vec<_> = comparisons
            .iter()
            .map(|(m, k, p, w)| {
                json!({"mechanism": mechanisms[*m].as_str(), "against": mechanisms[0].as_str(), "output": OUTPUTS[*k].0,
                    "unit": OUTPUTS[*k].1, "paired_difference": p, "welch": w,
                    "significant_paired_5pct": p.map(|p| p.ci_lo > 0.0 || p.ci_hi < 0.0)})
            })
            .collect();
        let failed_json: Vec<_> = failed.iter().map(|(j, e)| json!({"draw": j, "reason": e})).collect();
        let v = json!({
            "system": system.name, "samples": n, "seed": args.seed, "duration_s": duration,
            "params": names, "log_normal": (0..d).map(|i| i < nc).collect::<Vec<_>>(),
            "from": args.from.as_ref().map(|p| p.display().to_string()),
            "mechanisms": per, "comparisons": cmp, "repeats": repeats,
            "failed": failed_json, "seconds": seconds,
        });
        super::print_pretty(&v)?;
        warn();
        return Ok(());
    }
    println!(
        "uncertainty of {}: {n} draws (seed {}) of {} ({}), {} runs of {} s in {:.1} s",
        system.name,
        args.seed,
        names.join(", "),
        if nc > 0 {
            format!(
                "{nc} log-normal and correlated from {}, {} normal",
                args.from.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
                d - nc
            )
        } else {
            "independent normals".to_string()
        },
        n * mechanisms.len(),
        units::eng(duration),
        seconds
    );
    println!(
        "\n  {:<10} {:<12} {:>22} {:>10} {:>10} {:>10} {:>6}",
        "mechanism", "output", "mean ± σ", "p5", "p50", "p95", "n"
    );
    for (m, mech) in mechanisms.iter().enumerate() {
        for (k, (name, unit, _)) in OUTPUTS.iter().enumerate() {
            let out = format!("{name} [{unit}]");
            match summaries[m][k] {
                Some(s) => println!(
                    "  {:<10} {:<12} {:>22} {:>10} {:>10} {:>10} {:>6}",
                    label(mech.as_str()),
                    out,
                    format!("{} ± {}", sig(s.mean), sig(s.sd)),
                    sig(s.p5),
                    sig(s.p50),
                    sig(s.p95),
                    s.n
                ),
                None => println!(
                    "  {:<10} {:<12} {:>22}",
                    label(mech.as_str()),
                    out,
                    "— (fewer than 2 runs)"
                ),
            }
        }
    }
    if !comparisons.is_empty() {
        println!(
            "\n  paired over the same draws (difference against {ref_label}, 95 % t interval); and as the paper would: Welch's t-test of {repeats} repeats each"
        );
    }
    for (m, k, p, w) in &comparisons {
        let (name, unit, _) = OUTPUTS[*k];
        let head = format!("{} − {ref_label} {name}", label(mechanisms[*m].as_str()));
        match p {
            Some(p) => {
                let rel = summaries[0][*k].map(|s| p.mean / s.mean * 100.0).unwrap_or(f64::NAN);
                let verdict = if p.ci_lo > 0.0 || p.ci_hi < 0.0 {
                    "differ"
                } else {
                    "do not differ significantly"
                };
                println!(
                    "  {head:<22} {} {unit} [{}, {}] ({:+.1} %), paired p {}: {verdict}; Welch ({repeats} each): t = {}, p {}",
                    sig(p.mean),
                    sig(p.ci_lo),
                    sig(p.ci_hi),
                    rel,
                    pval(p.p),
                    w.map_or("—".into(), |w| format!("{:.2}", w.t)),
                    w.map_or("—".into(), |w| pval(w.p)),
                );
            }
            None => println!("  {head:<22} — (fewer than 2 pairs)"),
        }
    }
    warn();
    Ok(())
}

/// Four significant digits.
fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "—".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    format!("{x:.digits$}")
}

fn pval(p: f64) -> String {
    if !p.is_finite() {
        "—".into()
    } else if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("= {p:.4}")
    }
}

/// A draw as `name = value` pairs (SI for the calibrated ones, the file's text for paths).
fn draw_text(names: &[String], x: &[f64], space: &airloop_lab::study::Space, nc: usize) -> String {
    let cal: Vec<String> = names
        .iter()
        .zip(x)
        .take(nc)
        .map(|(n, v)| format!("{n} = {v:e} SI"))
        .collect();
    let rest = point_text(space, &x[nc..]);
    cal.into_iter()
        .chain((!rest.is_empty()).then_some(rest))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_calibration_json_is_read_and_bad_ones_are_named() {
        let dir = std::env::temp_dir().join(format!("airloop-unc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("cal.json");
        std::fs::write(
            &good,
            r#"{"system": "double_bellows", "params": [
                {"param": "valve_c:inlet1", "value_si": 1.5e-9, "std_uncertainty_si": 3e-11},
                {"param": "pump_free_flow", "value_si": 5.9e-5, "std_uncertainty_si": 5.9e-7}],
                "correlation": [1.0, -0.5, -0.5, 1.0]}"#,
        )
        .unwrap();
        let Calibration {
            system,
            params,
            correlation: corr,
        } = read_calibration(&good).unwrap();
        assert_eq!(system, "double_bellows");
        assert_eq!(params[1].0, FreeParam::PumpFreeFlow);
        assert!((params[0].2 - 0.02).abs() < 1e-12 && (params[1].2 - 0.01).abs() < 1e-12);
        assert_eq!(corr, vec![1.0, -0.5, -0.5, 1.0]);
        for (text, want) in [
            (r#"{"params": []}"#, "empty"),
            (
                r#"{"params": [{"param": "warp", "value_si": 1, "std_uncertainty_si": 1}]}"#,
                "params[0].param",
            ),
            (
                r#"{"params": [{"param": "pump_free_flow", "value_si": 1, "std_uncertainty_si": 0}]}"#,
                "pinned",
            ),
            (
                r#"{"params": [{"param": "pump_free_flow", "value_si": 1, "std_uncertainty_si": 0.1},
                   {"param": "tank_volume:tank", "value_si": 1, "std_uncertainty_si": 0.1}], "correlation": [1, 0, 0]}"#,
                "3 values for 2",
            ),
        ] {
            let p = dir.join("bad.json");
            std::fs::write(&p, text).unwrap();
            let e = read_calibration(&p).unwrap_err().to_string();
            assert!(e.contains("--from") && e.contains(want), "{text}: {e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
