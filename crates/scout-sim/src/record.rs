//! A record of a run's samples that stays within a fixed number of entries however long the
//! run: every sample until it is full, then every second one over the whole run, then every
//! fourth, and so on. A short run (every test and benchmark) keeps every sample; a 24-hour
//! soak run keeps an evenly spaced picture of the whole day in the same memory as 10 minutes.

/// Samples at a fixed cap, evenly thinned (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Decimated<T> {
    items: Vec<T>,
    cap: usize,
    /// Every `stride`-th sample offered is kept (a power of two).
    stride: u64,
    /// Samples offered so far.
    offered: u64,
}

impl<T> Decimated<T> {
    /// An empty record of at most `cap` samples (at least 2).
    pub fn new(cap: usize) -> Self {
        Self {
            items: Vec::new(),
            cap: cap.max(2),
            stride: 1,
            offered: 0,
        }
    }

    /// Offers the next sample; it is kept (and `true` returned) if it falls on the current
    /// stride.
    pub fn push(&mut self, item: T) -> bool {
        let at = self.offered;
        self.offered += 1;
        if !at.is_multiple_of(self.stride) {
            return false;
        }
        if self.items.len() == self.cap {
            // Keep the samples at even positions: those at multiples of twice the stride.
            let mut i = 0;
            self.items.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.stride *= 2;
            if !at.is_multiple_of(self.stride) {
                return false;
            }
        }
        self.items.push(item);
        true
    }

    /// Replaces the last sample kept (the final state of a run, which must not be thinned
    /// away), or keeps it if there is none.
    pub fn set_last(&mut self, item: T) {
        match self.items.last_mut() {
            Some(last) => *last = item,
            None => self.items.push(item),
        }
    }

    /// The samples kept, oldest first.
    pub fn as_slice(&self) -> &[T] {
        &self.items
    }

    /// The samples kept.
    pub fn into_vec(self) -> Vec<T> {
        self.items
    }

    /// Number of samples kept.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// No sample kept.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The most samples kept.
    pub fn cap(&self) -> usize {
        self.cap
    }

    /// Every how many samples offered one is kept now (1 until the record first fills).
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// Samples offered so far.
    pub fn offered(&self) -> u64 {
        self.offered
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_the_cap_every_sample_is_kept() {
        let mut r = Decimated::new(8);
        for i in 0..8 {
            r.push(i);
        }
        assert_eq!(r.as_slice(), [0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(r.stride(), 1);
    }

    #[test]
    fn past_the_cap_the_record_stays_evenly_spaced_over_the_whole_run() {
        let mut r = Decimated::new(8);
        for i in 0..9 {
            r.push(i);
        }
        assert_eq!(r.as_slice(), [0, 2, 4, 6, 8]);
        for i in 9..1000 {
            r.push(i);
        }
        // Evenly spaced from the start, at the current stride.
        let kept = r.as_slice();
        assert!(kept.len() <= 8);
        assert_eq!(kept[0], 0);
        let stride = r.stride() as i32;
        assert!(kept.windows(2).all(|w| w[1] - w[0] == stride), "{kept:?}");
        assert!(*kept.last().unwrap() > 1000 - 2 * stride, "{kept:?}");
    }

    #[test]
    fn the_record_never_exceeds_its_cap() {
        for cap in [2, 3, 7, 64] {
            let mut r = Decimated::new(cap);
            for i in 0..10_000u32 {
                r.push(i);
                assert!(r.len() <= cap, "cap {cap}: {} kept", r.len());
            }
            assert_eq!(r.offered(), 10_000);
        }
    }

    #[test]
    fn the_last_sample_can_be_set() {
        let mut r = Decimated::new(4);
        r.set_last(1);
        assert_eq!(r.as_slice(), [1]);
        for i in 2..20 {
            r.push(i);
        }
        r.set_last(99);
        assert_eq!(*r.as_slice().last().unwrap(), 99);
    }
}
