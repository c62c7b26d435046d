//! Summary statistics shared by the std crates' stages, reports, tests and benches.

/// The median of `values`, which are sorted in place (by [`f64::total_cmp`]): the middle value
/// of an odd count, the mean of the two middle values of an even count.
///
/// An empty slice gives `0.0`. NaNs sort after every number (positive NaN) or before every
/// number (negative NaN), as `total_cmp` orders them.
pub fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    // Values equal under `total_cmp` have the same bits, so an unstable sort leaves the slice
    // exactly as a stable one would.
    values.sort_unstable_by(f64::total_cmp);
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m]
    } else {
        0.5 * (values[m - 1] + values[m])
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn odd_even_and_empty() {
        assert_eq!(median(&mut []), 0.0);
        assert_eq!(median(&mut [3.0]), 3.0);
        let mut odd = [5.0, 1.0, 3.0];
        assert_eq!(median(&mut odd), 3.0);
        assert_eq!(odd, [1.0, 3.0, 5.0]);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(&mut [-0.0, 0.0]), 0.0);
    }
}
