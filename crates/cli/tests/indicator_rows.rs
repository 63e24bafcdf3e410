//! The result rows' derived indicators (docs/model.md §9) reach the user: always in `--json`,
//! and as short extra tables in the text of `compare`.

mod common;
use common::*;

#[test]
fn json_rows_carry_recirculation_strokes_walk_and_the_speed_indicator() {
    let d = scratch("indicator_rows", "json");
    let v = json(&airloop(&d, &["--json", "compare", "quadruped", "--no-plots"]));
    for r in v["results"].as_array().unwrap() {
        let x = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {r}"));
        // Delivered + lost in the link = what left the donor (zero for DIDO).
        let sum = x("exergy_recirculation_delivered_mwh_per_cycle") + x("exergy_link_loss_mwh_per_cycle");
        assert!((sum - x("exergy_recirculated_mwh_per_cycle")).abs() < 1e-12, "{r}");
        assert_eq!(r["groups"], 3);
        assert!((x("stroke_frequency_hz") - 3.0 * x("frequency_hz")).abs() < 1e-12);
        // The file's stride: walk time = 900 mm / (stride · f).
        assert_eq!(r["walk_distance_mm"], 900.0);
        let t = 900.0 / (x("stride_mm") * x("frequency_hz"));
        assert!((x("walk_time_s") - t).abs() < 1e-9 * t, "{r}");
        let q = x("p_high_kpa") * x("actuator_volume_ml") * x("frequency_hz") / x("tank_pressure_kpa");
        assert!((x("speed_indicator_ml_per_s") - q).abs() < 1e-9 * q, "{r}");
    }
    let iear = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["mechanism"] == "iear")
        .unwrap();
    assert!(iear["exergy_recirculation_delivered_mwh_per_cycle"].as_f64().unwrap() > 0.0);
}

#[test]
fn compare_text_shows_the_exergy_and_the_walk_in_their_own_tables() {
    let d = scratch("indicator_rows", "text");
    let o = airloop(&d, &["compare", "quadruped", "--no-plots"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for needle in ["lost in link", "p_high·V·f/p_tank", "e (mWh/stroke)", "900 mm in "] {
        assert!(out.contains(needle), "no `{needle}` in:\n{out}");
    }
}
