//! Pairing RGB and depth frames by header stamp, in the spirit of message_filters'
//! ApproximateTime policy with a maximum interval (`slop`).
//!
//! The rule, over the whole recorded sequences (a bag is known in full, so no queueing):
//! sort each stream by stamp (stable, so equal stamps keep their recorded order); RGB `r` and
//! depth `d` are paired when `d` is the depth nearest to `r`, `r` is the RGB nearest to `d`
//! (nearest ties go to the earlier message) and `|stamp(r) - stamp(d)| <= slop`. Each message
//! is in at most one pair, pairs come out in time order and never cross (a later RGB never
//! takes an earlier depth), and a frame without a partner is dropped and counted. Like
//! ApproximateTime, a pair is the tightest available around both of its messages; unlike its
//! online form, the result does not depend on arrival order or queue sizes.

/// One matched pair: indices into the original (unsorted) RGB and depth sequences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pair {
    pub rgb: usize,
    pub depth: usize,
}

/// Indices of `stamps` in ascending stamp order (stable).
fn order(stamps: &[u64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..stamps.len()).collect();
    idx.sort_by_key(|&i| stamps[i]);
    idx
}

/// Position in `sorted` (indices into `stamps`, ascending) of the stamp nearest to `t`; ties go
/// to the earlier one. `None` if `sorted` is empty.
fn nearest(stamps: &[u64], sorted: &[usize], t: u64) -> Option<usize> {
    if sorted.is_empty() {
        return None;
    }
    // First position whose stamp is >= t.
    let hi = sorted.partition_point(|&i| stamps[i] < t);
    if hi == 0 {
        return Some(0);
    }
    let below = stamps[sorted[hi - 1]];
    let lo = sorted.partition_point(|&i| stamps[i] < below);
    if hi == sorted.len() {
        return Some(lo);
    }
    // `lo` is the earliest of the run of equal stamps at `hi - 1`; `hi` is already the earliest
    // of its run.
    let above = stamps[sorted[hi]];
    if t - below <= above - t {
        Some(lo)
    } else {
        Some(hi)
    }
}

/// The pairs of `rgb_stamps` and `depth_stamps` (nanoseconds) under the rule above, in time
/// order.
pub fn pair_frames(rgb_stamps: &[u64], depth_stamps: &[u64], slop_ns: u64) -> Vec<Pair> {
    let rs = order(rgb_stamps);
    let ds = order(depth_stamps);
    let mut pairs = Vec::new();
    for (rpos, &r) in rs.iter().enumerate() {
        let t = rgb_stamps[r];
        let Some(dpos) = nearest(depth_stamps, &ds, t) else {
            break;
        };
        let d = ds[dpos];
        let td = depth_stamps[d];
        if nearest(rgb_stamps, &rs, td) != Some(rpos) {
            continue;
        }
        if t.abs_diff(td) <= slop_ns {
            pairs.push(Pair { rgb: r, depth: d });
        }
    }
    pairs
}
