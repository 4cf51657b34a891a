//! Samples the recorder never got, counted from gaps in each writer's
//! sequence numbers (a DDS writer numbers its samples 1, 2, 3, ...): lost on
//! the wire (best-effort topics), evicted from a full subscription queue
//! before the recorder took them, or given up by a reliable writer. This is
//! what rosbag2 reports as lost messages (the RMW's message-lost event);
//! RustDDS does not raise that event (`SampleLost` is not implemented in
//! 0.15), so the recorder counts it from the samples themselves.
//!
//! Counting starts at the first sample seen from a writer (what a writer
//! published before the recorder matched it is not lost); a sample that
//! arrives after a later one (best effort may reorder) was counted as lost
//! when the later one came and is taken back.

use std::collections::{BTreeMap, HashMap};
use transport::ros2_client::Gid;

/// Lost samples per topic (by subscription index).
#[derive(Debug, Default)]
pub struct LostSamples {
    /// Highest sequence number seen per (subscription, writer).
    last: HashMap<(usize, Gid), i64>,
    lost: BTreeMap<usize, u64>,
}

impl LostSamples {
    /// Takes one received sample's writer and sequence number.
    pub fn observe(&mut self, index: usize, publisher: Gid, sequence_number: i64) {
        let last = self.last.entry((index, publisher)).or_insert(sequence_number);
        if sequence_number > *last {
            let skipped = u64::try_from(sequence_number - *last - 1).unwrap_or(0);
            if skipped > 0 {
                *self.lost.entry(index).or_default() += skipped;
            }
            *last = sequence_number;
        } else if sequence_number < *last {
            if let Some(n) = self.lost.get_mut(&index) {
                *n = n.saturating_sub(1);
            }
        }
    }

    /// Lost samples of subscription `index`.
    pub fn of(&self, index: usize) -> u64 {
        self.lost.get(&index).copied().unwrap_or(0)
    }

    /// Lost samples of every subscription.
    pub fn total(&self) -> u64 {
        self.lost.values().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gid(b: u8) -> Gid {
        let mut bytes = [0u8; 16];
        bytes[15] = b;
        Gid::from(bytes)
    }

    #[test]
    fn gaps_per_writer_and_topic_are_lost_samples() {
        let mut l = LostSamples::default();
        // Writer A on topic 0 from its sample 5 on (the first 4 were before we matched).
        for s in [5, 6, 9, 10, 14] {
            l.observe(0, gid(1), s);
        }
        assert_eq!(l.of(0), 2 + 3);
        // Writer B on the same topic, numbered on its own.
        for s in [1, 2, 3] {
            l.observe(0, gid(2), s);
        }
        assert_eq!(l.of(0), 5);
        // The same writer on another topic is another subscription.
        l.observe(1, gid(1), 100);
        l.observe(1, gid(1), 102);
        assert_eq!((l.of(1), l.total()), (1, 6));
        // Reordered: 13 after 14 was counted lost and is taken back.
        l.observe(0, gid(1), 13);
        assert_eq!((l.of(0), l.total()), (4, 5));
        assert_eq!(l.of(7), 0);
    }
}
