//! A histogram of durations in fixed bins, for quantiles over runs of any length in constant
//! memory (a live hand's command ages, a real-time loop's periods).

/// Durations in `bins` bins of `bin` s, and the largest seen.
#[derive(Debug, Clone)]
pub struct Histogram {
    bin: f64,
    len: usize,
    bins: Vec<u32>,
    over: u64,
    count: u64,
    max: f64,
}

impl Histogram {
    /// `len` bins of `bin` s (allocated at the first value).
    pub fn new(bin: f64, len: usize) -> Self {
        Self {
            bin,
            len,
            bins: Vec::new(),
            over: 0,
            count: 0,
            max: 0.0,
        }
    }

    /// Counts `v` s (a NaN or negative value in the first bin).
    pub fn push(&mut self, v: f64) {
        if self.bins.is_empty() {
            self.bins = vec![0; self.len];
        }
        self.count += 1;
        self.max = self.max.max(v);
        let k = (v.max(0.0) / self.bin) as usize;
        match self.bins.get_mut(k) {
            Some(b) => *b = b.saturating_add(1),
            None => self.over += 1,
        }
    }

    /// Values counted.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The largest, s (NaN before any).
    pub fn max(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { self.max }
    }

    /// The `q` quantile, s: the upper edge of its bin (no more than the largest value), the
    /// largest value beyond the last bin; NaN before any.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let rank = (q.clamp(0.0, 1.0) * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (k, b) in self.bins.iter().enumerate() {
            seen += u64::from(*b);
            if seen >= rank {
                return ((k + 1) as f64 * self.bin).min(self.max);
            }
        }
        self.max
    }

    /// p50, p99 and the largest, s.
    pub fn summary(&self) -> [f64; 3] {
        [self.quantile(0.5), self.quantile(0.99), self.max()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_a_bin_of_the_sorted_values() {
        let mut h = Histogram::new(1e-5, 1000);
        assert!(h.quantile(0.5).is_nan() && h.max().is_nan());
        // 0.1, 0.2, …, 10 ms: the median is 5 ms, p99 9.9 ms (within a 10 µs bin); 2 s is
        // beyond the bins.
        for k in 1..=100 {
            h.push(k as f64 * 1e-4);
        }
        assert!(
            (h.quantile(0.5) - 5e-3).abs() <= 1e-5,
            "{}",
            h.quantile(0.5)
        );
        assert!(
            (h.quantile(0.99) - 9.9e-3).abs() <= 1e-5,
            "{}",
            h.quantile(0.99)
        );
        h.push(2.0);
        assert_eq!(h.max(), 2.0);
        assert_eq!(h.quantile(1.0), 2.0);
        assert_eq!(h.count(), 101);
    }
}
