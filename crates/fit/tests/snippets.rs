//! TOML snippets parse as TOML and carry the fitted values under the documented keys; fits refuse
//! inputs that cannot determine them.

use airloop_fit::snippet::keys;
use airloop_fit::{
    CurveFit, FitError, FitQuality, FlowDomain, FlowSamples, Iso6358, Iso6358Fit, Iso6358Options, LinearPumpFlow,
    LinearPumpPower, OpenDegreeSamples, Polynomial, PumpFlowCurve, PumpPowerCurve, PumpSamples, Quartic, QuarticFit,
    SavitzkyGolay, SgConfig, TimingFitOptions, ValveTiming, ValveTimingFit, fit_iso6358, fit_pump_flow, fit_quartic,
    fit_valve_timing, iso6358_snippet, pump_snippet, quartic_snippet, valve_snippet,
};

const P_A: f64 = 101_325.0;
const QUALITY: FitQuality = FitQuality {
    r_squared: 0.999,
    rms: 1e-7,
    n_samples: 1000,
};

fn parse(s: &str) -> toml::Table {
    s.parse::<toml::Table>()
        .unwrap_or_else(|e| panic!("not TOML: {e}\n{s}"))
}

fn str_at<'a>(t: &'a toml::Table, path: &[&str]) -> &'a str {
    let mut v = t.get(path[0]).unwrap_or_else(|| panic!("no {}", path[0]));
    for k in &path[1..] {
        v = v.get(k).unwrap_or_else(|| panic!("no {k} in {v}"));
    }
    v.as_str().unwrap_or_else(|| panic!("{v} is not a string"))
}

#[test]
fn pump_snippet_writes_free_flow_in_l_min_and_zero_pressure_in_gauge_kpa() {
    let flow = CurveFit {
        model: LinearPumpFlow {
            free_flow_kg_s: 3.0e-3 / 60.0 * (P_A / (287.05 * 293.15)),
            zero_flow_p_pa: P_A + 200e3,
        },
        quality: QUALITY,
        domain_pa: (P_A, P_A + 150e3),
    };
    let power = CurveFit {
        model: LinearPumpPower {
            power_at_ambient_w: 4.0,
            slope_w_per_pa: 0.02e-3,
        },
        quality: QUALITY,
        domain_pa: (P_A, P_A + 150e3),
    };
    let s = pump_snippet(PumpFlowCurve::Linear(&flow), Some(PumpPowerCurve::Linear(&power)));
    assert!(
        s.contains("[pump]\nflow = { kind = \"linear\", free_flow = \"3 L/min\", zero_at = \"200 kPa\" }\n"),
        "{s}"
    );
    let t = parse(&s);
    assert_eq!(str_at(&t, &[keys::PUMP, keys::PUMP_POWER, keys::AT_ZERO]), "4 W");
    assert_eq!(str_at(&t, &[keys::PUMP, keys::PUMP_POWER, keys::SLOPE]), "0.02 W/kPa");

    let poly = CurveFit {
        model: Polynomial {
            coefficients: vec![6e-5, -3e-5, 1e-7],
        },
        quality: QUALITY,
        domain_pa: (P_A, P_A + 150e3),
    };
    let t = parse(&pump_snippet(PumpFlowCurve::Polynomial(&poly), None));
    let flow = &t[keys::PUMP][keys::PUMP_FLOW];
    assert_eq!(flow[keys::KIND].as_str(), Some(keys::KIND_POLYNOMIAL));
    let c: Vec<f64> = flow[keys::COEFFICIENTS]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert_eq!(c, vec![6e-5, -3e-5, 1e-7]);
    assert_eq!(flow[keys::DOMAIN].as_array().unwrap()[1].as_str(), Some("150 kPa"));
}

fn domain() -> FlowDomain {
    FlowDomain {
        p_high_pa: (P_A + 2e3, P_A + 200e3),
        p_low_pa: (P_A, P_A + 120e3),
    }
}

#[test]
fn iso6358_snippet_writes_c_in_dm3_per_s_bar_and_b_as_a_float() {
    let fit = Iso6358Fit {
        model: Iso6358 {
            c_m3_per_s_pa: 0.15e-8,
            b: 0.3,
            m: 0.5,
            r_lam: 0.995,
        },
        quality: QUALITY,
        domain: domain(),
    };
    let s = iso6358_snippet("inlet", &fit).unwrap();
    assert!(
        s.contains("[flow_law.inlet]\nkind = \"iso6358\"\nC = \"0.15 dm3/(s*bar)\"\nb = 0.3\n"),
        "{s}"
    );
    let t = parse(&s);
    let law = &t[keys::FLOW_LAW]["inlet"];
    assert_eq!(law[keys::SUBSONIC_EXPONENT].as_float(), Some(0.5));
    assert_eq!(
        law[keys::DOMAIN][keys::P_LOW].as_array().unwrap()[1].as_str(),
        Some("120 kPa")
    );
    assert!(matches!(
        iso6358_snippet("a b", &fit),
        Err(FitError::InvalidName { .. })
    ));
}

#[test]
fn quartic_snippet_keeps_all_fifteen_coefficients_in_order() {
    let mut coefficients = [0.0; 15];
    for (i, c) in coefficients.iter_mut().enumerate() {
        *c = (i as f64 - 7.0) * 1.5e-4;
    }
    let fit = QuarticFit {
        model: Quartic {
            coefficients,
            p_high_range_pa: [2e3, 200e3],
            p_low_range_pa: [0.0, 120e3],
        },
        quality: QUALITY,
        domain: domain(),
    };
    let t = parse(&quartic_snippet("link_12", &fit).unwrap());
    let law = &t[keys::FLOW_LAW]["link_12"];
    assert_eq!(law[keys::KIND].as_str(), Some(keys::KIND_QUARTIC));
    let c: Vec<f64> = law[keys::COEFFICIENTS]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert_eq!(c, coefficients.to_vec());
    assert_eq!(
        law[keys::DOMAIN][keys::P_HIGH].as_array().unwrap()[0].as_str(),
        Some("2 kPa")
    );
}

#[test]
fn valve_snippet_writes_times_in_seconds() {
    let fit = ValveTimingFit {
        timing: ValveTiming {
            tau_on_s: 0.2,
            tau_off_s: 0.15,
        },
        quality: QUALITY,
    };
    let s = valve_snippet("inlet", &fit).unwrap();
    assert!(
        s.contains("[valve.inlet]\ntau_on = \"0.2 s\"\ntau_off = \"0.15 s\"\n"),
        "{s}"
    );
    parse(&s);
}

#[test]
fn fits_refuse_inputs_that_cannot_determine_them() {
    // A "pump" whose flow rises with pressure.
    let rising = PumpSamples {
        p_tank_pa: vec![P_A, P_A + 1e4, P_A + 2e4],
        mass_flow_kg_s: vec![1e-5, 2e-5, 3e-5],
    };
    assert!(matches!(fit_pump_flow(&rising, 1), Err(FitError::NonPhysical { .. })));
    // All samples at one pressure: no slope can be found.
    let flat = PumpSamples {
        p_tank_pa: vec![P_A + 1e4; 50],
        mass_flow_kg_s: vec![1e-5; 50],
    };
    assert!(matches!(fit_pump_flow(&flat, 1), Err(FitError::Singular { .. })));
    let nan = PumpSamples {
        p_tank_pa: vec![P_A, f64::NAN],
        mass_flow_kg_s: vec![1e-5, 1e-5],
    };
    assert!(matches!(
        fit_pump_flow(&nan, 1),
        Err(FitError::NonFinite { index: 1, .. })
    ));
    let few = FlowSamples {
        p_high_pa: vec![2e5; 5],
        p_low_pa: vec![1e5; 5],
        mass_flow_kg_s: vec![1e-4; 5],
    };
    assert!(matches!(
        fit_quartic(&few),
        Err(FitError::TooFewSamples { n: 5, min: 10, .. })
    ));
    let reversed = FlowSamples {
        p_high_pa: vec![1e5; 5],
        p_low_pa: vec![2e5; 5],
        mass_flow_kg_s: vec![1e-4; 5],
    };
    assert!(matches!(
        fit_iso6358(&reversed, Iso6358Options::default()),
        Err(FitError::NonPhysical { .. })
    ));
    let bad_r = Iso6358Options {
        r_lam: 1.0,
        ..Iso6358Options::default()
    };
    assert!(matches!(
        fit_iso6358(&few, bad_r),
        Err(FitError::InvalidParameter { name: "r_lam", .. })
    ));
    let empty = OpenDegreeSamples::default();
    assert!(fit_valve_timing(&empty, TimingFitOptions::default()).is_err());
    assert!(
        SavitzkyGolay::new(SgConfig {
            half_window: 0,
            order: 1
        })
        .is_err()
    );
}
