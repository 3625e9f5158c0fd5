//! The medians the benchmarks report. One rule everywhere: the middle item
//! by its key, the upper of the two middle ones for an even count (so a
//! reported median is always a value that was measured), NaN keys last.

/// The middle of `items` by `key`; `None` when there are none.
pub(crate) fn median_by<T: Clone>(items: &[T], key: impl Fn(&T) -> f64) -> Option<T> {
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by(|&a, &b| key(&items[a]).total_cmp(&key(&items[b])));
    order.get(items.len() / 2).map(|&i| items[i].clone())
}

/// The middle of `values`; `None` when there are none.
pub(crate) fn median(values: &[f64]) -> Option<f64> {
    median_by(values, |&v| v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_middle_measured_value() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        // Even count: the upper middle, not the mean of the two (2.5).
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(3.0));
        assert_eq!(median(&[]), None);
        // total_cmp puts a (positive) NaN after every number.
        assert_eq!(median(&[f64::NAN, 1.0, 2.0]), Some(2.0));
    }

    #[test]
    fn the_median_by_key_carries_its_whole_sample() {
        // (steps/s, collection s, learning s): the sample whose steps/s is
        // the median, with its own times, not the medians of each column.
        let samples = [(30.0, 1.0, 9.0), (10.0, 3.0, 7.0), (20.0, 2.0, 8.0)];
        assert_eq!(median_by(&samples, |s| s.0), Some((20.0, 2.0, 8.0)));
    }
}
