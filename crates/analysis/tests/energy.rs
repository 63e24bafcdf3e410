//! The isothermal exergy account against closed forms.

use airloop_analysis::{
    Air, AnalysisError, CycleWindow, P_ATM_PA, PassageFlow, PassageRole, R_S_AIR, T_AIR_K, energy_account,
};
use approx::assert_relative_eq;

fn times(n: usize, dt: f64) -> Vec<f64> {
    (0..n).map(|i| i as f64 * dt).collect()
}

#[test]
fn constant_flow_at_constant_pressure_carries_q_rs_t_ln_p_over_pa_times_t() {
    let t = times(2001, 0.01); // 0 … 20 s
    let n = t.len();
    let q = 2.0e-5; // kg/s
    let p_tank = 2.2e5;
    let p_chamber = 1.6e5;
    let m = vec![q; n];
    let up = vec![p_tank; n];
    let down = vec![p_chamber; n];
    let window = CycleWindow {
        start_s: 2.0,
        end_s: 12.0,
        cycles: 5,
    };
    let supply = PassageFlow {
        name: "in1",
        role: PassageRole::Supply,
        t_s: &t,
        mass_flow_kg_s: &m,
        p_upstream_abs_pa: &up,
        p_downstream_abs_pa: &down,
    };
    let acc = energy_account(&[supply], &window, &Air::default()).unwrap();
    let per_cycle = |p: f64| q * R_S_AIR * T_AIR_K * (p / P_ATM_PA).ln() * 10.0 / 5.0;
    assert_relative_eq!(
        acc.supplied_by_tank_j_per_cycle,
        per_cycle(p_tank),
        max_relative = 1e-12
    );
    assert_relative_eq!(
        acc.supply_delivered_j_per_cycle,
        per_cycle(p_chamber),
        max_relative = 1e-12
    );
    // throttling loss = q R T ln(p_up/p_down) · t / cycles
    assert_relative_eq!(
        acc.throttling_loss_j_per_cycle,
        q * R_S_AIR * T_AIR_K * (p_tank / p_chamber).ln() * 2.0,
        max_relative = 1e-9
    );
    assert_relative_eq!(acc.passages[0].mass_kg_per_cycle, q * 2.0, max_relative = 1e-12);
}

#[test]
fn exhaust_to_atmosphere_loses_all_its_exergy_and_a_buffer_keeps_part() {
    let t = times(101, 0.1); // 0 … 10 s
    let n = t.len();
    // a linearly falling exhaust flow: trapezoid is exact for the linear rate at constant p
    let m: Vec<f64> = t.iter().map(|&x| 3e-5 * (1.0 - x / 10.0)).collect();
    let chamber = vec![1.8e5; n];
    let atm = vec![P_ATM_PA; n];
    let buffer = vec![1.2e5; n];
    let window = CycleWindow {
        start_s: 0.0,
        end_s: 10.0,
        cycles: 2,
    };
    let to_atm = PassageFlow {
        name: "out1",
        role: PassageRole::Exhaust,
        t_s: &t,
        mass_flow_kg_s: &m,
        p_upstream_abs_pa: &chamber,
        p_downstream_abs_pa: &atm,
    };
    let acc = energy_account(&[to_atm], &window, &Air::default()).unwrap();
    let mass_per_cycle = 3e-5 * 10.0 / 2.0 / 2.0;
    let rt = R_S_AIR * T_AIR_K;
    assert_relative_eq!(
        acc.exhaust_j_per_cycle,
        mass_per_cycle * rt * (1.8e5 / P_ATM_PA).ln(),
        max_relative = 1e-12
    );
    assert_eq!(acc.exhaust_retained_j_per_cycle, 0.0);
    assert_relative_eq!(
        acc.exhaust_lost_j_per_cycle,
        acc.exhaust_j_per_cycle,
        max_relative = 1e-12
    );

    let to_buffer = PassageFlow {
        p_downstream_abs_pa: &buffer,
        ..to_atm
    };
    let acc = energy_account(&[to_buffer], &window, &Air::default()).unwrap();
    assert_relative_eq!(
        acc.exhaust_retained_j_per_cycle,
        mass_per_cycle * rt * (1.2e5 / P_ATM_PA).ln(),
        max_relative = 1e-12
    );
    assert_relative_eq!(
        acc.exhaust_lost_j_per_cycle,
        mass_per_cycle * rt * (1.8e5_f64 / 1.2e5).ln(),
        max_relative = 1e-12
    );
}

#[test]
fn recirculation_between_equal_pressures_destroys_nothing_and_reverse_flow_returns_exergy() {
    let t = times(11, 1.0);
    let n = t.len();
    let p = vec![1.5e5; n];
    // flow forth for 5 s then back for 5 s at equal pressures: net mass 0, net exergy 0
    let m: Vec<f64> = t.iter().map(|&x| 1e-5 * (5.0 - x)).collect();
    let link = PassageFlow {
        name: "link12",
        role: PassageRole::Recirculation,
        t_s: &t,
        mass_flow_kg_s: &m,
        p_upstream_abs_pa: &p,
        p_downstream_abs_pa: &p,
    };
    let window = CycleWindow {
        start_s: 0.0,
        end_s: 10.0,
        cycles: 1,
    };
    let acc = energy_account(&[link], &window, &Air::default()).unwrap();
    assert!(acc.recirculated_j_per_cycle.abs() < 1e-15);
    assert!(acc.throttling_loss_j_per_cycle.abs() < 1e-15);
    assert!(acc.passages[0].mass_kg_per_cycle.abs() < 1e-18);
}

#[test]
fn window_beyond_a_passage_series_and_bad_pressure_are_errors() {
    let t = times(11, 1.0);
    let m = vec![1e-5; 11];
    let p = vec![1.5e5; 11];
    let mut bad = p.clone();
    bad[3] = 0.0;
    let flow = PassageFlow {
        name: "in1",
        role: PassageRole::Supply,
        t_s: &t,
        mass_flow_kg_s: &m,
        p_upstream_abs_pa: &p,
        p_downstream_abs_pa: &p,
    };
    let window = CycleWindow {
        start_s: 5.0,
        end_s: 15.0,
        cycles: 2,
    };
    let e = energy_account(&[flow], &window, &Air::default()).unwrap_err();
    assert!(matches!(e, AnalysisError::WindowOutsideSeries { ref series, .. } if series == "in1"));
    let flow = PassageFlow {
        p_downstream_abs_pa: &bad,
        ..flow
    };
    let window = CycleWindow {
        start_s: 0.0,
        end_s: 10.0,
        cycles: 2,
    };
    let e = energy_account(&[flow], &window, &Air::default()).unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::PressureNotPositive { ref column, row: airloop_analysis::RowRef::Sample(3), .. }
                if column == "in1.p_downstream_abs_pa"
        ),
        "{e}"
    );
}

#[test]
fn a_link_delivers_the_exergy_at_the_receivers_pressure_and_loses_the_rest() {
    // 2 cycles of 5 s, constant 2e-5 kg/s from a donor at 180 kPa abs into a receiver whose
    // pressure rises linearly from 110 to 150 kPa abs: the delivered exergy integrates
    // ṁ R_s T ln(p_down/p_a) over the ramp, in closed form ∫ ln(a + b t) dt.
    let t = times(1001, 0.01);
    let n = t.len();
    let m = vec![2e-5; n];
    let up = vec![1.8e5; n];
    let down: Vec<f64> = t.iter().map(|&x| 1.1e5 + 4e3 * x).collect();
    let link = PassageFlow {
        name: "link12",
        role: PassageRole::Recirculation,
        t_s: &t,
        mass_flow_kg_s: &m,
        p_upstream_abs_pa: &up,
        p_downstream_abs_pa: &down,
    };
    let window = CycleWindow {
        start_s: 0.0,
        end_s: 10.0,
        cycles: 2,
    };
    let acc = energy_account(&[link], &window, &Air::default()).unwrap();
    let rt = R_S_AIR * T_AIR_K;
    let leaving = 2e-5 * 10.0 * rt * (1.8e5 / P_ATM_PA).ln() / 2.0;
    // ∫₀¹⁰ ln((1.1e5 + 4e3 t)/p_a) dt = [(u ln u − u)/4e3] from 1.1e5 to 1.5e5 − 10 ln p_a
    let g = |u: f64| (u * u.ln() - u) / 4e3;
    let arriving = 2e-5 * rt * (g(1.5e5) - g(1.1e5) - 10.0 * P_ATM_PA.ln()) / 2.0;
    assert_relative_eq!(acc.recirculated_j_per_cycle, leaving, max_relative = 1e-12);
    // trapezoidal rule on a 10 ms grid of a concave log: error ~ h²/12 · max|f''| ≪ 1e-6
    assert_relative_eq!(acc.recirculation_delivered_j_per_cycle, arriving, max_relative = 1e-6);
    assert_relative_eq!(
        acc.recirculation_link_loss_j_per_cycle,
        leaving - arriving,
        max_relative = 1e-5
    );
    assert!(acc.recirculation_link_loss_j_per_cycle > 0.0);
    assert_relative_eq!(
        acc.recirculation_link_loss_j_per_cycle,
        acc.throttling_loss_j_per_cycle,
        max_relative = 1e-12
    );
}
