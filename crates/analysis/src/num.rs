//! Numbers in messages: short, whatever their size.
//!
//! A user who types `1e300` must not get back a 301-digit positional decimal, and a value of
//! `1e-320` must not print as `0.000…`. [`Num`] is the one formatting rule for numbers in the
//! error messages of airloop's analysis and command line: plain decimals with up to 6
//! significant digits for magnitudes in [1e-3, 1e6), else engineering form (`-1e300`,
//! `12.5e-9`: the exponent a multiple of 3).

use std::fmt;

/// Significant digits kept in a message: enough to tell a typo from a limit.
const DIGITS: i32 = 6;

/// Display wrapper of a number in engineering form; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

/// `x` as [`Num`] prints it.
pub fn eng(x: f64) -> String {
    Num(x).to_string()
}

/// Up to `DIGITS` significant digits of `m` (1 <= |m| < 1000), trailing zeros dropped.
fn mantissa(m: f64, int_digits: i32) -> String {
    let decimals = (DIGITS - int_digits).max(0) as usize;
    let s = format!("{m:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if !x.is_finite() {
            return write!(f, "{x}");
        }
        if x == 0.0 {
            return f.write_str("0");
        }
        let a = x.abs();
        if (1e-3..1e6).contains(&a) {
            let int_digits = (a.log10().floor() as i32 + 1).max(1);
            return f.write_str(&mantissa(x, int_digits));
        }
        // Round to DIGITS significant digits before choosing the exponent, so that the
        // mantissa cannot round up to 1000 (999_999_999.9 is 1e9, not 1000e6).
        let sci = format!("{:.*e}", (DIGITS - 1) as usize, x);
        let (m, e) = sci.split_once('e').expect("{:e} has an exponent");
        let (m, e): (f64, i32) = (m.parse().expect("mantissa"), e.parse().expect("exponent"));
        let e3 = e.div_euclid(3) * 3;
        let m = m * 10f64.powi(e - e3);
        write!(f, "{}e{e3}", mantissa(m, e - e3 + 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordinary_numbers_stay_plain_and_short() {
        assert_eq!(eng(14.459850354661091), "14.4599");
        assert_eq!(eng(75.0), "75");
        assert_eq!(eng(-5000.0), "-5000");
        assert_eq!(eng(0.0015), "0.0015");
        assert_eq!(eng(0.0), "0");
        assert_eq!(eng(f64::NAN), "NaN");
        assert_eq!(eng(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn extreme_numbers_use_engineering_form_never_hundreds_of_digits() {
        assert_eq!(eng(-1e300), "-1e300");
        assert_eq!(eng(-4.98e295), "-49.8e294");
        assert_eq!(eng(1e-9), "1e-9");
        assert_eq!(eng(2.5e-8), "25e-9");
        assert_eq!(eng(1e-320), "9.99989e-321"); // a subnormal: 1e-320 is not representable
        assert_eq!(eng(1.2345678e7), "12.3457e6");
        assert_eq!(eng(9_999_999.9), "10e6");
        assert_eq!(eng(999_999_999.9), "1e9");
        for x in [1e300, -1e-320, f64::MAX, f64::MIN_POSITIVE, 5e-324] {
            assert!(eng(x).len() <= 14, "{x} printed as {}", eng(x));
        }
    }
}
