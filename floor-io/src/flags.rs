//! Parsers for numeric command-line flags, for clap's `value_parser` (`#[arg(long,
//! value_parser = floor_io::flags::positive)]`): a value that is not a finite number in the
//! flag's range is refused while the command line is read, so clap's message names the flag
//! and repeats the value as typed. [`show`] prints a number for a message in a readable
//! precision.
//!
//! `f32` flags are parsed as `f32`: `1e300` overflows to infinity and is refused as not
//! finite.

use core::str::FromStr;

/// A floating-point type a flag can hold.
pub trait FlagFloat: FromStr + Copy + PartialOrd + Into<f64> {
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
}

impl FlagFloat for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
}

impl FlagFloat for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
}

fn number<T: FlagFloat>(s: &str) -> Result<T, String> {
    let v: T = s
        .trim()
        .parse()
        .map_err(|_| "not a number (e.g. 0.5, 2, 1e-3)".to_owned())?;
    let x: f64 = v.into();
    if !x.is_finite() {
        return Err("must be a finite number (not nan or inf, nor too large for the flag)".into());
    }
    Ok(v)
}

/// Any finite number.
///
/// # Errors
/// Not a number, or not finite.
pub fn finite<T: FlagFloat>(s: &str) -> Result<T, String> {
    number(s)
}

/// A finite number `> 0`.
///
/// # Errors
/// Not a number, not finite, or not above zero.
pub fn positive<T: FlagFloat>(s: &str) -> Result<T, String> {
    let v = number::<T>(s)?;
    if v > T::ZERO {
        Ok(v)
    } else {
        Err("must be greater than 0".into())
    }
}

/// A finite number `>= 0`.
///
/// # Errors
/// Not a number, not finite, or negative.
pub fn non_negative<T: FlagFloat>(s: &str) -> Result<T, String> {
    let v = number::<T>(s)?;
    if v >= T::ZERO {
        Ok(v)
    } else {
        Err("must be 0 or more".into())
    }
}

/// A fraction or probability, `0 ..= 1`.
///
/// # Errors
/// Not a number, not finite, or outside `[0, 1]`.
pub fn fraction<T: FlagFloat>(s: &str) -> Result<T, String> {
    let v = number::<T>(s)?;
    if v >= T::ZERO && v <= T::ONE {
        Ok(v)
    } else {
        Err("must be between 0 and 1".into())
    }
}

/// A finite number in `lo ..= hi`.
///
/// # Errors
/// Not a number, not finite, or outside the range (the message gives it).
pub fn in_range<T: FlagFloat>(s: &str, lo: T, hi: T) -> Result<T, String> {
    let v = number::<T>(s)?;
    if v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!(
            "must be between {} and {}",
            show(lo.into()),
            show(hi.into())
        ))
    }
}

/// `x` for a message: at most 6 significant digits, in exponent form when very large or
/// very small (`1e300`, not 301 digits), `nan` and `inf` as such.
pub fn show(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a != 0.0 && !(1e-4..1e9).contains(&a) {
        let s = format!("{x:.5e}");
        // 1.50000e3 -> 1.5e3
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    } else {
        let digits = 5 - (a.log10().floor() as i32).clamp(-5, 8);
        let s = format!("{x:.*}", digits.max(0) as usize);
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            s
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_is_not_a_finite_number_in_range() {
        assert_eq!(finite::<f64>("-2.5"), Ok(-2.5));
        assert!(finite::<f64>("nan").is_err());
        assert!(finite::<f64>("inf").is_err());
        assert!(finite::<f64>("x").is_err());
        assert!(finite::<f32>("1e300").is_err(), "overflows f32");
        assert_eq!(finite::<f64>("1e300"), Ok(1e300));
        assert!(positive::<f64>("0").is_err());
        assert_eq!(positive::<f32>("1e-3"), Ok(1e-3));
        assert!(non_negative::<f64>("-1e-9").is_err());
        assert_eq!(non_negative::<f64>("0"), Ok(0.0));
        assert!(fraction::<f32>("1.01").is_err());
        assert_eq!(fraction::<f32>("1"), Ok(1.0));
        assert_eq!(in_range::<f64>("5", 1.0, 10.0), Ok(5.0));
        let e = in_range::<f64>("50", 1.0, 10.0).unwrap_err();
        assert_eq!(e, "must be between 1 and 10");
    }

    #[test]
    fn shows_numbers_readably() {
        assert_eq!(show(1e300), "1e300");
        assert_eq!(show(-1.5e12), "-1.5e12");
        assert_eq!(show(0.5), "0.5");
        assert_eq!(show(0.1 + 0.2), "0.3");
        assert_eq!(show(123.456789), "123.457");
        assert_eq!(show(2.0), "2");
        assert_eq!(show(0.0), "0");
        assert_eq!(show(2.7e-4), "0.00027");
        assert_eq!(show(3e-7), "3e-7");
        assert_eq!(show(f64::NAN), "NaN");
    }
}
