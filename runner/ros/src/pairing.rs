//! Online RGB-depth pairing with bounded queues, by the rule of `regolith_bag::sync`.
//!
//! Arriving messages wait in two queues of at most `capacity` entries each. After every
//! arrival the bag rule (`pair_frames`: mutual nearest stamps within `slop`) runs over the
//! queued stamps and its earliest pair is taken; everything queued on either side with an
//! earlier stamp than its member of that pair can no longer be paired under the rule (pairs
//! never cross) and is dropped. A full queue drops its oldest entry. Both kinds of drop are
//! counted. Unlike the bag, a pair is taken as soon as its two messages are mutual nearest
//! among those queued: a later message with a stamp between the two (possible only when the
//! pair's stamps differ) is not waited for, so a pair never waits for the next frame.

use regolith_bag::sync::pair_frames;
use std::collections::VecDeque;

/// Two bounded queues of stamped messages and the drop counts.
#[derive(Debug)]
pub struct Pairer<T> {
    rgb: VecDeque<(u64, T)>,
    depth: VecDeque<(u64, T)>,
    capacity: usize,
    slop_ns: u64,
    /// RGB messages dropped unpaired (superseded or queue full).
    pub dropped_rgb: u64,
    /// Depth messages dropped unpaired.
    pub dropped_depth: u64,
}

/// Pushes onto a bounded queue, dropping the oldest entry when full; returns the drops.
fn push_bounded<T>(q: &mut VecDeque<(u64, T)>, capacity: usize, item: (u64, T)) -> u64 {
    let mut dropped = 0;
    while q.len() >= capacity {
        q.pop_front();
        dropped += 1;
    }
    q.push_back(item);
    dropped
}

impl<T> Pairer<T> {
    /// Queues of `capacity` (at least 1) entries each; pairs within `slop_ns`.
    pub fn new(capacity: usize, slop_ns: u64) -> Self {
        Pairer {
            rgb: VecDeque::new(),
            depth: VecDeque::new(),
            capacity: capacity.max(1),
            slop_ns,
            dropped_rgb: 0,
            dropped_depth: 0,
        }
    }

    pub fn push_rgb(&mut self, stamp_ns: u64, msg: T) {
        self.dropped_rgb += push_bounded(&mut self.rgb, self.capacity, (stamp_ns, msg));
    }

    pub fn push_depth(&mut self, stamp_ns: u64, msg: T) {
        self.dropped_depth += push_bounded(&mut self.depth, self.capacity, (stamp_ns, msg));
    }

    /// Messages waiting for a partner (RGB, depth).
    pub fn queued(&self) -> (usize, usize) {
        (self.rgb.len(), self.depth.len())
    }

    /// The earliest pair available now (RGB, depth), if any.
    pub fn next_pair(&mut self) -> Option<(T, T)> {
        let rs: Vec<u64> = self.rgb.iter().map(|(s, _)| *s).collect();
        let ds: Vec<u64> = self.depth.iter().map(|(s, _)| *s).collect();
        let first = *pair_frames(&rs, &ds, self.slop_ns).first()?;
        let (rt, dt) = (rs[first.rgb], ds[first.depth]);
        let r = self.rgb.remove(first.rgb)?;
        let d = self.depth.remove(first.depth)?;
        let before = (self.rgb.len(), self.depth.len());
        self.rgb.retain(|(s, _)| *s >= rt);
        self.depth.retain(|(s, _)| *s >= dt);
        self.dropped_rgb += (before.0 - self.rgb.len()) as u64;
        self.dropped_depth += (before.1 - self.depth.len()) as u64;
        Some((r.1, d.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn equal_stamps_pair_at_once_in_either_arrival_order() {
        let mut p = Pairer::new(4, 20 * MS);
        p.push_rgb(100 * MS, "r0");
        assert_eq!(p.next_pair(), None);
        p.push_depth(100 * MS, "d0");
        assert_eq!(p.next_pair(), Some(("r0", "d0")));
        p.push_depth(200 * MS, "d1");
        p.push_rgb(200 * MS, "r1");
        assert_eq!(p.next_pair(), Some(("r1", "d1")));
        assert_eq!(p.queued(), (0, 0));
        assert_eq!((p.dropped_rgb, p.dropped_depth), (0, 0));
    }

    #[test]
    fn beyond_slop_no_pair_within_slop_pair() {
        let mut p = Pairer::new(4, 20 * MS);
        p.push_rgb(100 * MS, 1);
        p.push_depth(121 * MS, 2);
        assert_eq!(p.next_pair(), None);
        p.push_depth(115 * MS, 3);
        // 115 is nearer to 100 than 121 and within 20 ms.
        assert_eq!(p.next_pair(), Some((1, 3)));
        // 121 stays queued: it is later than the paired depth.
        assert_eq!(p.queued(), (0, 1));
    }

    #[test]
    fn messages_older_than_a_pair_are_dropped_and_counted() {
        let mut p = Pairer::new(8, 5 * MS);
        p.push_rgb(0, 'a'); // no depth near it
        p.push_depth(40 * MS, 'x'); // no RGB near it
        p.push_rgb(100 * MS, 'b');
        p.push_depth(101 * MS, 'y');
        assert_eq!(p.next_pair(), Some(('b', 'y')));
        assert_eq!((p.dropped_rgb, p.dropped_depth), (1, 1));
        assert_eq!(p.queued(), (0, 0));
    }

    #[test]
    fn a_full_queue_drops_its_oldest_and_counts_it() {
        let mut p = Pairer::new(3, 0);
        for i in 0..5u64 {
            p.push_rgb(i * 100 * MS, i);
        }
        assert_eq!(p.queued(), (3, 0));
        assert_eq!(p.dropped_rgb, 2);
        // The oldest two (0, 1) are gone: a depth at stamp 100 ms finds nothing.
        p.push_depth(100 * MS, 9);
        assert_eq!(p.next_pair(), None);
        p.push_depth(300 * MS, 10);
        assert_eq!(p.next_pair(), Some((3, 10)));
        // RGB 2 (200 ms) is older than the pair: dropped; depth 100 ms too.
        assert_eq!((p.dropped_rgb, p.dropped_depth), (3, 1));
        assert_eq!(p.queued(), (1, 0));
    }

    #[test]
    fn zero_capacity_is_one() {
        let mut p = Pairer::new(0, 0);
        p.push_rgb(5, 'r');
        p.push_depth(5, 'd');
        assert_eq!(p.next_pair(), Some(('r', 'd')));
    }
}
