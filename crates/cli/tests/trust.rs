//! What `compare` and `run` say they run (issue 8): a file's own phase list runs once as
//! `custom`, the templates on request; working-point errors name the option; the mechanism
//! options refuse names they do not know.

mod common;
use common::*;

const DB: &str = include_str!("../../config/systems/double_bellows.toml");

/// The double bellows with its own two-phase list (DIDO by hand), written into `dir`.
fn custom_file(dir: &std::path::Path) -> String {
    let phases = "[[controller.phase]]\nlabel = \"fill c1\"\nactions = [ { open = \"inlet1\", until = [{ node = \"c1\", at_least = \"p_high\" }] },\n  { open = \"outlet2\", until = [{ node = \"c2\", at_most = \"p_low\" }] } ]\n\n[[controller.phase]]\nlabel = \"fill c2\"\nactions = [ { open = \"inlet2\", until = [{ node = \"c2\", at_least = \"p_high\" }] },\n  { open = \"outlet1\", until = [{ node = \"c1\", at_most = \"p_low\" }] } ]\n\n[simulation]";
    std::fs::write(dir.join("custom.toml"), DB.replacen("[simulation]", phases, 1)).unwrap();
    "custom.toml".into()
}

fn mechanisms(v: &serde_json::Value) -> Vec<String> {
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["mechanism"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn compare_runs_a_custom_phase_list_once_labelled_custom() {
    let d = scratch("trust", "custom");
    let f = custom_file(&d);
    let v = json(&airloop(
        &d,
        &["--json", "compare", &f, "--no-plots", "--duration", "6s"],
    ));
    assert_eq!(mechanisms(&v), ["custom"], "{v}");
    let o = airloop(&d, &["compare", &f, "--no-plots", "--duration", "6s"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("\ncustom "), "{out}");
    assert!(!out.contains("DIDO") && !out.contains("IEAR"), "{out}");
}

#[test]
fn compare_runs_the_templates_of_a_custom_file_when_asked() {
    let d = scratch("trust", "custom-templates");
    let f = custom_file(&d);
    let v = json(&airloop(
        &d,
        &[
            "--json",
            "compare",
            &f,
            "--no-plots",
            "--duration",
            "6s",
            "--mechanism",
            "dido,iear",
        ],
    ));
    assert_eq!(mechanisms(&v), ["dido", "iear"], "{v}");
    let f_of = |i: usize| v["results"][i]["cycles"].as_u64().unwrap();
    assert_ne!(f_of(0), f_of(1), "IEAR is its template, not the custom list again: {v}");
}

#[test]
fn working_point_options_do_not_apply_to_a_custom_list() {
    let d = scratch("trust", "custom-p-high");
    let f = custom_file(&d);
    let o = airloop(&d, &["run", &f, "--p-high", "60kPa", "--duration", "2s"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--p-high"), "{}", stderr(&o));
}

#[test]
fn a_recirculation_stop_above_the_swing_names_the_option() {
    let d = scratch("trust", "dp");
    let o = airloop(&d, &["compare", "--dp", "100kPa", "--no-plots"]);
    assert!(!o.status.success(), "{}", stdout(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--dp 100 kPa") && e.contains("below p_high − p_low = 65 kPa"),
        "{e}"
    );
    // DIDO alone does not use Δp.
    let o = airloop(
        &d,
        &[
            "compare",
            "--dp",
            "100kPa",
            "--mechanism",
            "dido",
            "--no-plots",
            "--duration",
            "2s",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn unknown_mechanisms_are_refused_listing_the_allowed_ones() {
    let d = scratch("trust", "turbo");
    for args in [
        &["analyze", "log.csv", "--mechanism", "turbo"][..],
        &["run", "double_bellows", "--mechanism", "turbo"][..],
        &["compare", "--mechanism", "dido,turbo"][..],
    ] {
        let o = airloop(&d, args);
        assert!(!o.status.success(), "{args:?}");
        let e = stderr(&o);
        assert!(
            e.contains("turbo") && e.contains("dido, iear, eear, iear+eear"),
            "{args:?}: {e}"
        );
    }
}
