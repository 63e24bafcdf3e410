//! Repeat statistics (Supplementary Note 13) on hand-computed examples.

use airloop_analysis::{
    AnalysisError, GroupBy, P_ATM_PA, RowRef, RunResult, energy_per_cycle_std, read_results_csv, repeat_stats,
};
use approx::assert_relative_eq;

fn runs() -> Vec<RunResult> {
    // f = 0.48, 0.50, 0.49 Hz; P_valves = 1.0, 1.2, 1.1 W; P_pump = 3.0, 3.2, 3.4 W
    [(0.48, 1.0, 3.0), (0.50, 1.2, 3.2), (0.49, 1.1, 3.4)]
        .iter()
        .map(|&(f, pv, pp)| RunResult {
            frequency_hz: f,
            tank_pressure_abs_pa: P_ATM_PA + 120e3 + 1e3 * (pv - 1.1) * 10.0,
            valve_power_w: pv,
            pump_power_w: pp,
        })
        .collect()
}

/// The seed's printed σ_e (Supplementary Note 13), which swaps σ_f and σ_P.
fn seed_printed_sigma_e(p: f64, sigma_p: f64, f: f64, sigma_f: f64) -> f64 {
    ((sigma_f / f).powi(2) + (p * sigma_p / (f * f)).powi(2)).sqrt()
}

#[test]
fn means_and_sample_standard_deviations_match_a_hand_calculation() {
    let s = repeat_stats(&runs(), "hand").unwrap();
    assert_eq!(s.n, 3);
    // hand: f̄ = 0.49, σ_f = √((0.01² + 0.01² + 0)/2) = 0.01
    assert_relative_eq!(s.frequency_hz.mean, 0.49, max_relative = 1e-12);
    assert_relative_eq!(s.frequency_hz.std, 0.01, max_relative = 1e-9);
    assert_relative_eq!(s.valve_power_w.std, 0.1, max_relative = 1e-9);
    assert_relative_eq!(s.pump_power_w.mean, 3.2, max_relative = 1e-12);
    assert_relative_eq!(s.pump_power_w.std, 0.2, max_relative = 1e-9);
    // P̄ = 4.3 W, σ_P = √(0.1² + 0.2²) = √0.05
    assert_relative_eq!(s.system_power_w.mean, 4.3, max_relative = 1e-12);
    assert_relative_eq!(s.system_power_w.std, 0.05f64.sqrt(), max_relative = 1e-9);
    // tank pressure 119, 121, 120 kPa gauge → σ = 1 kPa
    assert_relative_eq!(s.tank_pressure_gauge_kpa.mean, 120.0, max_relative = 1e-9);
    assert_relative_eq!(s.tank_pressure_gauge_kpa.std, 1.0, max_relative = 1e-6);
    // ē = 4.3/0.49 = 8.775510 J; σ_e = √((0.2236068/0.49)² + (4.3·0.01/0.2401)²)
    //   = √(0.4563404² + 0.1790920²) = √(0.2082466 + 0.0320739) = 0.4902249 J
    assert_relative_eq!(s.energy_j_per_cycle.mean, 8.775_510_2, max_relative = 1e-7);
    assert_relative_eq!(s.energy_j_per_cycle.std, 0.490_224_9, max_relative = 1e-6);
    assert_relative_eq!(s.energy_mwh_per_cycle.std, 0.490_224_9 / 3.6, max_relative = 1e-6);
}

#[test]
fn seed_printed_sigma_e_differs_from_the_propagated_one() {
    let (p, sp, f, sf) = (4.3, 0.05f64.sqrt(), 0.49, 0.01);
    let ours = energy_per_cycle_std(p, sp, f, sf);
    let seed = seed_printed_sigma_e(p, sp, f, sf);
    // 0.490 J against 4.005 "J": the swap is not a rounding matter
    assert_relative_eq!(seed, 4.004_672, max_relative = 1e-5);
    assert!((seed / ours) > 8.0);
}

/// xorshift64* and Box–Muller: enough randomness for a Monte-Carlo check without a dependency.
struct Normal(u64);
impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn sample(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[test]
fn propagated_sigma_e_matches_a_monte_carlo_of_p_over_f_and_the_seed_print_does_not() {
    // independent normal P and f with the Double Bellows' order of magnitude (§13):
    // e = P/f; first-order Taylor: δe = δP/f − P δf/f², hence our formula.
    let (p, sp, f, sf) = (14.0, 0.3, 0.49, 0.01);
    let mut rng = Normal(0x9E37_79B9_7F4A_7C15);
    let n = 200_000;
    let e: Vec<f64> = (0..n)
        .map(|_| (p + sp * rng.sample()) / (f + sf * rng.sample()))
        .collect();
    let mean = e.iter().sum::<f64>() / n as f64;
    let std = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let ours = energy_per_cycle_std(p, sp, f, sf);
    let seed = seed_printed_sigma_e(p, sp, f, sf);
    assert_relative_eq!(std, ours, max_relative = 0.02);
    assert!((seed - std).abs() / std > 1.0, "seed {seed} vs MC {std}");
}

#[test]
fn a_single_run_cannot_give_a_sample_deviation() {
    let e = repeat_stats(&runs()[..1], "DIDO 75 kPa").unwrap_err();
    assert_eq!(
        e,
        AnalysisError::TooFewRuns {
            group: "DIDO 75 kPa".into(),
            n: 1,
            lines: vec![]
        }
    );
}

const TABLE: &str = "\
mechanism,p_high_kpa,run,frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w
DIDO,75,1,0.48,119,1.0,3.0
IEAR,75,1,0.98,121,1.4,3.1
DIDO,75,2,0.50,121,1.2,3.2
IEAR,75,2,1.02,121,1.4,3.1
DIDO,75,3,0.49,120,1.1,3.4
";

#[test]
fn results_table_is_grouped_by_the_chosen_columns() {
    let by = GroupBy::Columns(vec!["mechanism".into(), "p_high_kpa".into()]);
    let groups = read_results_csv(TABLE.as_bytes(), &by).unwrap();
    assert_eq!(groups.len(), 2);
    assert_eq!(
        groups[0].key,
        vec![
            ("mechanism".to_string(), "DIDO".to_string()),
            ("p_high_kpa".to_string(), "75".to_string())
        ]
    );
    let dido = &groups[0].stats;
    assert_eq!(dido.n, 3);
    assert_relative_eq!(dido.energy_j_per_cycle.std, 0.490_224_9, max_relative = 1e-6);
    assert_relative_eq!(dido.tank_pressure_gauge_kpa.mean, 120.0, max_relative = 1e-9);
    let iear = &groups[1].stats;
    assert_eq!(iear.n, 2);
    assert_relative_eq!(iear.frequency_hz.mean, 1.0, max_relative = 1e-12);
    assert_relative_eq!(iear.system_power_w.std, 0.0);
}

#[test]
fn grouping_by_every_other_column_splits_runs_and_then_fails_on_n_equal_one() {
    // with the `run` column in the key every group has one run; the first is on line 2
    let e = read_results_csv(TABLE.as_bytes(), &GroupBy::AllOtherColumns).unwrap_err();
    assert!(
        matches!(e, AnalysisError::TooFewRuns { n: 1, ref group, ref lines } if group.contains("run=1") && lines == &[2]),
        "{e}"
    );
    assert!(e.to_string().contains("(line 2)"), "{e}");
}

#[test]
fn a_results_table_with_a_column_twice_names_it_and_both_positions() {
    // S7: the second frequency_hz column used to be ignored silently
    let table =
        "frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w,frequency_hz\n1,120,1,3,999\n1,120,1,3,999\n";
    let e = read_results_csv(table.as_bytes(), &GroupBy::AllOtherColumns).unwrap_err();
    assert_eq!(
        e,
        AnalysisError::DuplicateColumn {
            column: "frequency_hz".into(),
            first: 1,
            second: 5
        }
    );
}

#[test]
fn negative_powers_and_frequencies_in_a_results_table_are_refused_with_their_line() {
    for (column, table) in [
        (
            "pump_power_w",
            "frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w\n1,120,1,3\n1,120,1,-1000\n",
        ),
        (
            "valve_power_w",
            "frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w\n1,120,-1,3\n1,120,1,3\n",
        ),
        (
            "frequency_hz",
            "frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w\n-1e300,120,1,3\n1,120,1,3\n",
        ),
    ] {
        let e = read_results_csv(table.as_bytes(), &GroupBy::AllOtherColumns).unwrap_err();
        assert!(
            matches!(e, AnalysisError::Negative { column: ref c, row: RowRef::Line(2 | 3), .. } if c == column),
            "{column}: {e}"
        );
        // U4: -1e300 is printed short, never as 301 digits
        assert!(e.to_string().len() < 200, "{e}");
    }
}

#[test]
fn results_table_with_a_bad_cell_names_column_and_line() {
    let bad = TABLE.replace("0.50,121", "fast,121");
    let e = read_results_csv(bad.as_bytes(), &GroupBy::AllOtherColumns).unwrap_err();
    assert!(
        matches!(e, AnalysisError::Parse { ref column, row: airloop_analysis::RowRef::Line(4), .. } if column == "frequency_hz"),
        "{e}"
    );
    let missing = "mechanism,frequency_hz\nDIDO,0.5\n";
    let e = read_results_csv(missing.as_bytes(), &GroupBy::AllOtherColumns).unwrap_err();
    assert!(matches!(e, AnalysisError::MissingColumn { ref column, .. } if column == "tank_pressure_kpa"));
}
