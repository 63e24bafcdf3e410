//! The playground's JSON functions against the lab they wrap: the numbers the page shows are
//! the lab's (and so `airloop compare --json`'s and `airloop sweep --json`'s) to the bit, and
//! bad input ends in an error object that says where, never a panic.

use airloop_control::Mechanism;
use airloop_lab::{Experiment, SweepGrid};
use airloop_web::api;
use serde_json::{Value, json};

fn db_text() -> &'static str {
    airloop_config::embedded()
        .iter()
        .find(|(n, _)| *n == "double_bellows")
        .unwrap()
        .1
}

/// The number texts of `"key":` in `text`, in order. serde_json's own parser may be one unit
/// in the last place off (JavaScript's `JSON.parse`, which the page uses, is exact), so exact
/// comparisons read the text with Rust's exact `str::parse`.
fn numbers_of(text: &str, key: &str) -> Vec<f64> {
    let pat = format!("\"{key}\":");
    text.match_indices(&pat)
        .map(|(i, _)| {
            let rest = &text[i + pat.len()..];
            let end = rest.find([',', '}', ']']).unwrap_or(rest.len());
            rest[..end].trim().parse::<f64>().unwrap_or(f64::NAN)
        })
        .collect()
}

fn call(f: fn(&str) -> String, req: &Value) -> Value {
    serde_json::from_str(&f(&req.to_string())).expect("every answer is JSON")
}

/// The system file with its controller's p_high replaced (without `set`, which is tested on
/// its own).
fn db_at_p_high(p_high: &str) -> String {
    let old = r#"p_high = "75 kPa""#;
    assert!(db_text().contains(old));
    db_text().replace(old, &format!(r#"p_high = "{p_high}""#))
}

#[test]
fn simulate_gives_the_lab_s_compare_rows_bit_for_bit() {
    let req = json!({"toml": db_text(), "label": "embedded:double_bellows", "mechanisms": ["dido", "iear"]});
    let text = api::simulate(&req.to_string());
    let out: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(out["ok"], true, "{out}");
    // What `airloop compare` runs: the system's working point, the whole trace kept (plots on).
    let system = airloop_config::parse(db_text(), "embedded:double_bellows").unwrap();
    let mut base = Experiment::from_system(&system, Mechanism::Dido);
    base.full_trace = true;
    let lab = airloop_lab::compare(&system, &[Mechanism::Dido, Mechanism::Iear], &base);
    let runs = out["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for (k, (run, r)) in runs.iter().zip(&lab).enumerate() {
        let row = &r.as_ref().unwrap().row;
        assert_eq!(run["mechanism"], row.mechanism.as_str());
        // Bit for bit: the answer has the shortest text that reads back to the same f64.
        assert_eq!(
            numbers_of(&text, "frequency_hz")[k].to_bits(),
            row.frequency_hz.to_bits()
        );
        assert_eq!(
            numbers_of(&text, "energy_mwh_per_cycle")[k].to_bits(),
            row.energy_mwh_per_cycle.to_bits()
        );
        // Every field of the row: the same keys, the same values (numbers exact).
        let lab_row = serde_json::to_value(row).unwrap();
        let ours = run["row"].as_object().unwrap();
        assert_eq!(ours.len(), lab_row.as_object().unwrap().len());
        for (key, v) in lab_row.as_object().unwrap() {
            match v.as_f64() {
                Some(x) => assert_eq!(numbers_of(&text, key)[k].to_bits(), x.to_bits(), "{key}"),
                None => assert_eq!(&ours[key], v, "{key}"),
            }
        }
        assert!(row.steady && row.frequency_hz > 0.3, "a real run: {row:?}");
    }
    let (d, i) = (&lab[0].as_ref().unwrap().row, &lab[1].as_ref().unwrap().row);
    let vs = &out["vs_dido"][0];
    assert_eq!(vs["mechanism"], "iear");
    let f_change = (i.frequency_hz / d.frequency_hz - 1.0) * 100.0;
    assert_eq!(vs["f_change_pct"].as_f64().unwrap().to_bits(), f_change.to_bits());
    // IEAR recirculates: it is faster and cheaper than DIDO (main-text Table 1)
    assert!(vs["f_change_pct"].as_f64().unwrap() > 10.0 && vs["e_change_pct"].as_f64().unwrap() < -10.0);
}

#[test]
fn the_default_compare_set_is_the_system_s_and_the_trace_is_at_the_asked_rate() {
    let out = call(
        api::simulate,
        &json!({"toml": db_text(), "trace_hz": 50, "duration_s": 10}),
    );
    assert_eq!(out["ok"], true, "{out}");
    let system = airloop_config::parse(db_text(), "x").unwrap();
    let names: Vec<&str> = system.mechanisms().iter().map(|m| m.as_str()).collect();
    let got: Vec<&str> = out["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["mechanism"].as_str().unwrap())
        .collect();
    assert_eq!(got, names);
    assert_eq!(out["system"]["nodes"], json!(["tank", "c1", "c2"]));
    assert_eq!(out["system"]["chambers"], json!(["c1", "c2"]));
    assert_eq!(out["system"]["p_high_pa"], 75e3);
    let trace = &out["runs"][0]["trace"];
    let t = trace["t_s"].as_array().unwrap();
    // 10 s at 50 Hz, both ends
    assert_eq!(t.len(), 501, "{}", t.len());
    assert_eq!(t[1].as_f64(), Some(0.02));
    // keys in the file's order, one column per sample; the tank starts at 125 kPa (its file)
    let p = trace["p_gauge_kpa"].as_object().unwrap();
    assert_eq!(p.len(), 3);
    assert_eq!(p["tank"].as_array().unwrap().len(), t.len());
    assert!((p["tank"][0].as_f64().unwrap() - 125.0).abs() < 1e-3);
    assert_eq!(trace["command"].as_object().unwrap().len(), 6);
    let gamma_max = trace["open_degree"]["inlet1"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g.as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(gamma_max > 0.9 && gamma_max <= 1.0, "the inlet opens: {gamma_max}");
}

#[test]
fn a_bad_toml_is_an_error_at_its_line_and_column() {
    let text = db_text().replacen(r#"volume = "1 L""#, r#"volume = "1 parsec""#, 1);
    let line = text.lines().position(|l| l.contains("parsec")).unwrap() + 1;
    let out = call(api::simulate, &json!({"toml": text, "label": "pasted.toml"}));
    assert_eq!(out["ok"], false);
    let e = &out["error"];
    assert_eq!(e["line"], line, "{e}");
    assert_eq!(e["column"], 10, "the value's column: {e}");
    // The command line's text: file:line:column: path: message
    let msg = e["message"].as_str().unwrap();
    assert!(msg.starts_with(&format!("pasted.toml:{line}:10: ")), "{msg}");
    assert!(msg.contains("parsec"), "{msg}");
    let syntax = call(api::simulate, &json!({"toml": "name = \"x\"\n[node\n"}));
    assert_eq!(syntax["error"]["line"], 2, "{syntax}");
}

#[test]
fn a_stall_is_reported_in_its_run_and_does_not_fail_the_answer() {
    // The pump holds the tank at 120–125 kPa: a chamber can never reach 150 kPa.
    let out = call(
        api::simulate,
        &json!({"toml": db_at_p_high("150 kPa"), "mechanisms": ["dido"], "duration_s": 20}),
    );
    assert_eq!(out["ok"], true, "{out}");
    let run = &out["runs"][0];
    assert_eq!(run["stall"], true, "{run}");
    let msg = run["error"].as_str().unwrap();
    assert!(
        msg.starts_with("stalled at t = ") && msg.contains("never held"),
        "{msg}"
    );
    // The same text as the lab's row note (what `airloop compare` prints)
    let system = airloop_config::parse(&db_at_p_high("150 kPa"), "x").unwrap();
    let mut e = Experiment::from_system(&system, Mechanism::Dido);
    e.options.duration_s = 20.0;
    e.full_trace = true;
    let r = airloop_lab::run(&system, &e).unwrap();
    assert_eq!(Some(msg), r.row.note.as_deref());
    assert!(run["trace"]["t_s"].as_array().is_some_and(|t| !t.is_empty()));
}

#[test]
fn sweep_points_are_the_lab_s_sweep_rows() {
    let req = json!({"toml": db_text(), "mechanisms": ["dido", "iear"], "duration_s": 30,
                     "p_high": {"from": "60 kPa", "to": "80 kPa", "step": "10 kPa"}});
    let size = call(api::sweep_size, &req);
    assert_eq!(size, json!({"ok": true, "runs": 6}));
    let system = airloop_config::parse(db_text(), "x").unwrap();
    let mut base = Experiment::from_system(&system, Mechanism::Dido);
    base.options.duration_s = 30.0;
    let grid = SweepGrid {
        mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
        p_high_pa: vec![60e3, 70e3, 80e3],
        dp_pa: vec![base.dp_pa],
    };
    let lab = airloop_lab::sweep(&system, &grid, &base, &|| {});
    for (i, r) in lab.iter().enumerate() {
        let text = api::sweep_point(&req.to_string(), i);
        let out: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(out["ok"], true, "{out}");
        let lab_row = serde_json::to_value(r.as_ref().unwrap()).unwrap();
        for (key, v) in lab_row.as_object().unwrap() {
            match v.as_f64() {
                Some(x) => assert_eq!(numbers_of(&text, key)[0].to_bits(), x.to_bits(), "run {i}: {key}"),
                None => assert_eq!(&out["row"][key], v, "run {i}: {key}"),
            }
        }
    }
    let past: Value = serde_json::from_str(&api::sweep_point(&req.to_string(), 6)).unwrap();
    assert!(past["error"]["message"].as_str().unwrap().contains("6 runs"), "{past}");
}

/// `"row": "core"`, as the page asks for its f and e curves: the lab's core rows, every field
/// to the bit (the exergy and Figure S1 ones null, as JSON writes NaN); a bad value is refused
/// naming the field.
#[test]
fn core_sweep_points_are_the_lab_s_core_rows() {
    let mut req = json!({"toml": db_text(), "mechanisms": ["iear"], "duration_s": 30,
                         "p_high": ["60 kPa", "80 kPa"], "row": "core"});
    let system = airloop_config::parse(db_text(), "x").unwrap();
    let mut base = Experiment::from_system(&system, Mechanism::Iear);
    base.options.duration_s = 30.0;
    base.core_only = true;
    for (i, p_high_pa) in [60e3, 80e3].into_iter().enumerate() {
        let lab = airloop_lab::run_row(
            &system,
            &Experiment {
                p_high_pa,
                ..base.clone()
            },
        )
        .unwrap();
        let text = api::sweep_point(&req.to_string(), i);
        let out: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(out["ok"], true, "{out}");
        assert!(out["row"]["exergy_supplied_mwh_per_cycle"].is_null(), "{out}");
        for (key, v) in serde_json::to_value(&lab).unwrap().as_object().unwrap() {
            match v.as_f64() {
                Some(x) => assert_eq!(numbers_of(&text, key)[0].to_bits(), x.to_bits(), "run {i}: {key}"),
                None => assert_eq!(&out["row"][key], v, "run {i}: {key}"),
            }
        }
    }
    req["row"] = json!("lean");
    let bad: Value = serde_json::from_str(&api::sweep_size(&req.to_string())).unwrap();
    assert_eq!(bad["error"]["path"], "row", "{bad}");
    assert!(bad["error"]["message"].as_str().unwrap().contains("'lean'"), "{bad}");
}

/// `simulate` with `"row": "core"`, as the page asks for its table: each run's row is the
/// full answer's with the exergy and Figure S1 fields null, every other field the same text
/// (the same f64), and the trace the same to the last digit, though the core run plots from
/// one run at the trace's rate rather than joining two; for the default trace rate, a low
/// one, the CSV's 1 kHz (a whole trace), and a stall. A bad value is refused naming the
/// field.
#[test]
fn a_core_simulation_is_the_full_one_without_the_exergy_and_figure_s1_fields() {
    let stalled = db_at_p_high("400 kPa");
    for (toml, hz) in [
        (db_text(), None),
        (db_text(), Some(50.0)),
        (db_text(), Some(1000.0)),
        (stalled.as_str(), None),
    ] {
        let mut req = json!({"toml": toml, "mechanisms": ["dido", "iear"], "duration_s": 30});
        if let Some(hz) = hz {
            req["trace_hz"] = json!(hz);
        }
        let full = call(api::simulate, &req);
        req["row"] = json!("core");
        let core = call(api::simulate, &req);
        assert_eq!(full["ok"], true, "{full}");
        assert_eq!(core["ok"], true, "{core}");
        for (f, c) in full["runs"]
            .as_array()
            .unwrap()
            .iter()
            .zip(core["runs"].as_array().unwrap())
        {
            let what = format!("{} at {hz:?} Hz", f["mechanism"]);
            assert_eq!(f["trace"], c["trace"], "{what}: the plotted trace");
            assert!(f["trace"]["t_s"].as_array().is_some_and(|t| t.len() > 10), "{what}");
            assert_eq!(f["error"], c["error"], "{what}");
            let (Some(fr), Some(cr)) = (f["row"].as_object(), c["row"].as_object()) else {
                assert_eq!(f["stall"], true, "{what}: a run without a row stalled");
                assert_eq!(c["stall"], true, "{what}");
                continue;
            };
            assert_eq!(fr.keys().collect::<Vec<_>>(), cr.keys().collect::<Vec<_>>(), "{what}");
            for (key, v) in fr {
                if key.starts_with("exergy") || key == "actuator_volume_ml" || key == "speed_indicator_ml_per_s" {
                    assert!(cr[key].is_null(), "{what}: {key} = {}", cr[key]);
                } else {
                    // serde_json reads the shortest text exactly for these (written by Rust).
                    assert_eq!(&cr[key], v, "{what}: {key}");
                }
            }
            assert!(fr.keys().any(|k| k.starts_with("exergy")) && !fr["exergy_supplied_mwh_per_cycle"].is_null());
        }
        assert_eq!(full["vs_dido"], core["vs_dido"]);
    }
    let sim = json!({"toml": db_text(), "mechanisms": ["dido"], "duration_s": 5, "row": "lean"});
    let refused = call(api::simulate, &sim);
    assert_eq!(refused["error"]["path"], "row", "{refused}");
}

#[test]
fn a_sweep_is_bounded_before_it_starts() {
    let req = json!({"toml": db_text(), "p_high": {"from": "50 kPa", "to": "100 kPa", "step": "1 Pa"}});
    let out = call(api::sweep_size, &req);
    let msg = out["error"]["message"].as_str().unwrap();
    assert!(msg.contains("at most 10000 are allowed"), "{msg}");
    assert_eq!(out["error"]["path"], "p_high");
    // a point below p_low is refused before any run, naming it
    let low = json!({"toml": db_text(), "mechanisms": ["dido"], "p_high": ["50 kPa", "5 kPa"]});
    let out = call(api::sweep_size, &low);
    assert!(
        out["error"]["message"].as_str().unwrap().contains("p_high = 5 kPa"),
        "{out}"
    );
}

#[test]
fn bad_requests_are_error_objects_that_name_the_field() {
    for (req, path, needle) in [
        (json!({"toml": db_text(), "duration_s": -1}), "duration_s", "positive"),
        (json!({"toml": db_text(), "trace_hz": 5000}), "trace_hz", "at most 1000"),
        (
            json!({"toml": db_text(), "mechanisms": ["iaer"]}),
            "mechanisms",
            "unknown mechanism 'iaer'",
        ),
        (
            json!({"toml": db_text(), "mechanisms": ["eear"]}),
            "mechanisms",
            "no exhaust buffer",
        ),
        (
            json!({"toml": db_text(), "p_high": ["50 kPa"]}),
            "p_high",
            "axis of a sweep",
        ),
    ] {
        let out = call(api::simulate, &req);
        assert_eq!(out["ok"], false, "{req}");
        assert_eq!(out["error"]["path"], path, "{out}");
        assert!(out["error"]["message"].as_str().unwrap().contains(needle), "{out}");
    }
    for bad in ["", "{", "[]", r#"{"toml": 3}"#, r#"{"toml": "", "durration_s": 3}"#] {
        let out: Value = serde_json::from_str(&api::simulate(bad)).unwrap();
        assert_eq!(out["ok"], false, "{bad}");
        assert!(
            out["error"]["message"]
                .as_str()
                .unwrap()
                .starts_with("the request is not valid")
        );
    }
    let out: Value = serde_json::from_str(&api::system_toml("double_bellow")).unwrap();
    assert!(out["error"]["message"].as_str().unwrap().contains("double_bellows"));
}

#[test]
fn a_run_over_the_engine_s_limits_is_refused_before_it_starts_in_its_run() {
    let t = std::time::Instant::now();
    let out = call(
        api::simulate,
        &json!({"toml": db_text(), "mechanisms": ["dido"], "duration_s": 1e9}),
    );
    assert_eq!(out["ok"], true, "{out}");
    let run = &out["runs"][0];
    assert_eq!(run["stall"], false, "{run}");
    let msg = run["error"].as_str().unwrap();
    assert!(msg.starts_with("DIDO: ") && msg.contains("limit"), "{msg}");
    // refused from the numbers, not after simulating (1e9 s would take weeks)
    assert!(t.elapsed().as_secs_f64() < 5.0);
}

#[test]
fn every_embedded_system_is_listed_and_its_text_loads() {
    let list: Value = serde_json::from_str(&api::systems()).unwrap();
    let list = list.as_array().unwrap();
    assert_eq!(list.len(), airloop_config::embedded().len());
    for s in list {
        let name = s["name"].as_str().unwrap();
        assert!(
            !s["description"].as_str().unwrap().starts_with("(does not load"),
            "{name}"
        );
        let t: Value = serde_json::from_str(&api::system_toml(name)).unwrap();
        assert_eq!(t["ok"], true);
        assert!(airloop_config::parse(t["toml"].as_str().unwrap(), name).is_ok());
    }
}

#[test]
fn set_edits_by_config_s_paths_keep_the_file_s_layout_and_give_the_file_s_numbers() {
    let req = json!({"toml": db_text(), "mechanisms": ["dido"], "duration_s": 30,
                     "set": {"controller.p_high": "60 kPa", "node.tank.volume": 0.002, "solenoid.tau_on": "0.15 s",
                             "pump.flow.free_flow": "3 L/min"}});
    let text = api::simulate(&req.to_string());
    let out: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(out["ok"], true, "{out}");
    let edited = out["toml"].as_str().unwrap();
    // The same file with three values changed: comments and line count kept.
    assert_eq!(edited.lines().count(), db_text().lines().count());
    assert!(
        edited.contains(r#"p_high = "60 kPa"              # seed (main-text Table 1 working point)"#),
        "{edited}"
    );
    assert!(edited.contains(r#"volume = "0.002 m3""#), "{edited}");
    assert!(edited.contains(r#"tau_on = "0.15 s""#), "{edited}");
    assert!(
        edited.contains(r#"free_flow = "3 L/min", zero_at"#),
        "an inline table: {edited}"
    );
    assert_eq!(out["system"]["p_high_pa"], 60e3);
    // The numbers of the file written with those values by hand.
    let by_hand = db_text()
        .replace(r#"p_high = "75 kPa""#, r#"p_high = "60 kPa""#)
        .replacen(r#"volume = "1 L""#, r#"volume = "2 L""#, 1)
        .replace(r#"tau_on = "0.2 s""#, r#"tau_on = "150 ms""#)
        .replace(r#"free_flow = "2.75 L/min""#, r#"free_flow = "3 L/min""#);
    let system = airloop_config::parse(&by_hand, "x").unwrap();
    let mut e = Experiment::from_system(&system, Mechanism::Dido);
    e.options.duration_s = 30.0;
    e.full_trace = true;
    let row = airloop_lab::run(&system, &e).unwrap().row;
    assert_eq!(
        numbers_of(&text, "frequency_hz")[0].to_bits(),
        row.frequency_hz.to_bits()
    );
    assert_eq!(
        numbers_of(&text, "energy_mwh_per_cycle")[0].to_bits(),
        row.energy_mwh_per_cycle.to_bits()
    );
    // and they differ from the unedited file's (the edits took effect)
    let plain = call(
        api::simulate,
        &json!({"toml": db_text(), "mechanisms": ["dido"], "duration_s": 30}),
    );
    assert_ne!(
        plain["runs"][0]["row"]["frequency_hz"],
        out["runs"][0]["row"]["frequency_hz"]
    );
}

#[test]
fn a_bad_edit_is_an_error_at_the_edited_value_s_line_or_path() {
    let line = db_text().lines().position(|l| l.starts_with("p_high =")).unwrap() + 1;
    let out = call(
        api::simulate,
        &json!({"toml": db_text(), "label": "embedded:double_bellows", "set": {"controller.p_high": "60 parsec"}}),
    );
    assert_eq!(out["ok"], false);
    assert_eq!(out["error"]["line"], line, "{out}");
    assert_eq!(out["error"]["path"], "controller.p_high", "{out}");
    assert!(out["error"]["message"].as_str().unwrap().contains("parsec"), "{out}");
    // a working point the controller refuses, named by its key
    let low = call(api::simulate, &json!({"toml": db_text(), "set": {"p_high": "5 kPa"}}));
    assert_eq!(low["ok"], false, "{low}");
    assert!(low["error"]["message"].as_str().unwrap().contains("p_high"), "{low}");
    let nowhere = call(api::simulate, &json!({"toml": db_text(), "set": {"nonsense.x": "1 s"}}));
    assert_eq!(nowhere["error"]["path"], "nonsense.x", "{nowhere}");
    assert!(
        nowhere["error"]["message"].as_str().unwrap().contains("`nonsense`"),
        "{nowhere}"
    );
    let kind = call(api::simulate, &json!({"toml": db_text(), "set": {"p_high": [1, 2]}}));
    assert_eq!(kind["error"]["path"], "p_high", "{kind}");
    // the file's own error first, at its own line, even with edits asked for
    let broken = call(
        api::simulate,
        &json!({"toml": "name = \"x\"\n[node\n", "set": {"p_high": "60 kPa"}}),
    );
    assert_eq!(broken["error"]["line"], 2, "{broken}");
}

#[test]
fn a_stall_set_through_the_controls_is_reported_in_its_run() {
    let out = call(
        api::simulate,
        &json!({"toml": db_text(), "mechanisms": ["dido", "iear"], "duration_s": 20,
                "set": {"controller.p_high": "150 kPa"}}),
    );
    assert_eq!(out["ok"], true, "{out}");
    for run in out["runs"].as_array().unwrap() {
        assert_eq!(run["stall"], true, "{run}");
        assert!(run["error"].as_str().unwrap().starts_with("stalled at t = "), "{run}");
    }
    assert_eq!(out["vs_dido"], json!([]));
}

/// The row of a run whose file records at its own rate is the command line's too: `airloop
/// compare` computes its indicators from that record (at 500 Hz here, not the lab's 1 kHz),
/// so the page runs it as the command line does. And the CSV's 1 kHz trace has every sample.
#[test]
fn a_file_s_own_record_rate_gives_the_command_line_s_row_and_a_1_khz_trace_is_whole() {
    let text = db_text().replace(
        r#"sample_rate = "1 kHz""#,
        "sample_rate = \"1 kHz\"\nrecord_rate = \"500 Hz\"",
    );
    let req = json!({"toml": text, "mechanisms": ["dido"], "duration_s": 30, "trace_hz": 1000});
    let answer = api::simulate(&req.to_string());
    let out: Value = serde_json::from_str(&answer).unwrap();
    assert_eq!(out["ok"], true, "{out}");
    let system = airloop_config::parse(&text, "x").unwrap();
    let mut e = Experiment::from_system(&system, Mechanism::Dido);
    e.options.duration_s = 30.0;
    e.full_trace = true;
    let row = airloop_lab::run(&system, &e).unwrap().row;
    let at_1khz = {
        let mut e = e.clone();
        e.options.record_hz = None;
        airloop_lab::run(&system, &e).unwrap().row
    };
    // f is from the controller's cycle ends; the energy is a mean over the record's samples
    assert_ne!(
        row.energy_mwh_per_cycle.to_bits(),
        at_1khz.energy_mwh_per_cycle.to_bits(),
        "the rate matters"
    );
    assert_eq!(
        numbers_of(&answer, "frequency_hz")[0].to_bits(),
        row.frequency_hz.to_bits()
    );
    assert_eq!(
        numbers_of(&answer, "energy_mwh_per_cycle")[0].to_bits(),
        row.energy_mwh_per_cycle.to_bits()
    );
    // the file's 500 Hz record is all there is to show: 30 s, both ends
    assert_eq!(out["runs"][0]["trace"]["t_s"].as_array().unwrap().len(), 15_001);
    // without a rate of its own, 1 kHz is the trace the CSV asks for: every millisecond
    let plain = call(
        api::simulate,
        &json!({"toml": db_text(), "mechanisms": ["dido"], "duration_s": 5, "trace_hz": 1000}),
    );
    let t = plain["runs"][0]["trace"]["t_s"].as_array().unwrap();
    assert_eq!(t.len(), 5001);
    assert_eq!(t[1234].as_f64(), Some(1.234));
}

/// The plot is the run's from its start to its end at the asked rate, though its end comes
/// from the record the indicators were computed from: the same samples as one run recorded
/// whole at that rate, each value to the plot's rounding.
#[test]
fn the_plot_is_the_whole_run_at_the_asked_rate() {
    let hz = 200.0;
    let out = call(
        api::simulate,
        &json!({"toml": db_text(), "mechanisms": ["iear"], "trace_hz": hz}),
    );
    assert_eq!(out["ok"], true, "{out}");
    let trace = &out["runs"][0]["trace"];
    let system = airloop_config::parse(db_text(), "x").unwrap();
    let e = Experiment::from_system(&system, Mechanism::Iear);
    let opts = airloop_engine::Options {
        record_hz: Some(hz),
        ..e.options.clone()
    };
    let mut c = system.controller(e.program(), &e.thresholds(&system)).unwrap();
    let whole = airloop_engine::simulate(&system.network, &mut c, &opts)
        .unwrap()
        .trace
        .unwrap();
    let t = trace["t_s"].as_array().unwrap();
    let atm = system.network.air.p_atm_pa;
    assert_eq!(t.len(), whole.len(), "60 s at 200 Hz, both ends");
    let (mut dp, mut dg, mut cmd) = (0.0_f64, 0.0_f64, 0);
    for k in 0..whole.len() {
        assert!((t[k].as_f64().unwrap() - whole.t_s[k]).abs() < 1e-9, "sample {k}");
        for (i, name) in whole.node_names.iter().enumerate() {
            let p = trace["p_gauge_kpa"][name][k].as_f64().unwrap();
            dp = dp.max((p - (whole.p_abs_pa[i][k] - atm) / 1e3).abs());
        }
        for (v, name) in whole.valve_names.iter().enumerate() {
            let g = trace["open_degree"][name][k].as_f64().unwrap();
            dg = dg.max((g - whole.gamma[v][k]).abs());
            cmd += usize::from(trace["command"][name][k].as_u64() != Some(u64::from(whole.command[v][k])));
        }
    }
    assert_eq!(cmd, 0, "the commands at every sample");
    // half the rounding step (0.1 Pa, Γ 1e-5), and round-off
    assert!(dp <= 0.5e-4 + 1e-9, "{dp} kPa");
    assert!(dg <= 0.5e-5 + 1e-12, "{dg}");
}
