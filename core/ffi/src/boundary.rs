//! The pointer boundary: C pointer + length to a Rust slice, after every check that can be
//! made from the values alone (null, alignment, the byte length fits the address space, no
//! two regions overlap). What cannot be checked (that the memory is really the caller's,
//! initialised and not touched by another thread during the call) is the header's stated
//! contract.

use crate::status::{Fault, RegolithBufferKind, RegolithStatus};
use core::mem::size_of;

/// A caller region by address, for the overlap check.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Region {
    pub start: usize,
    pub bytes: usize,
    pub kind: RegolithBufferKind,
    /// Written by the call (two read-only regions may share memory).
    pub written: bool,
}

/// Checks `len` elements of `T` at `ptr`; returns the region.
pub(crate) fn region<T>(
    ptr: *const T,
    len: usize,
    kind: RegolithBufferKind,
    written: bool,
) -> Result<Region, Fault> {
    if ptr.is_null() {
        return Err(Fault::at(RegolithStatus::NullPointer, kind, "null pointer"));
    }
    if !ptr.is_aligned() {
        let text = "pointer not aligned for its element type";
        return Err(Fault::at(RegolithStatus::Misaligned, kind, text));
    }
    let start = ptr as usize;
    let past_end = "buffer extends past the end of the address space";
    let bytes = len
        .checked_mul(size_of::<T>())
        .filter(|&b| b <= isize::MAX as usize && start.checked_add(b).is_some())
        .ok_or(Fault::at(RegolithStatus::BufferLength, kind, past_end))?;
    Ok(Region {
        start,
        bytes,
        kind,
        written,
    })
}

/// Refuses any overlap of a written region with another region.
pub(crate) fn disjoint(regions: &[Region]) -> Result<(), Fault> {
    for (i, a) in regions.iter().enumerate() {
        for b in regions.iter().skip(i + 1) {
            let meet = a.bytes > 0
                && b.bytes > 0
                && a.start < b.start.saturating_add(b.bytes)
                && b.start < a.start.saturating_add(a.bytes);
            if meet && (a.written || b.written) {
                let kind = if a.written { a.kind } else { b.kind };
                return Err(Fault::at(RegolithStatus::Overlap, kind, "buffers overlap"));
            }
        }
    }
    Ok(())
}

/// A shared slice over a checked region.
///
/// # Safety
/// `region` came from [`region`] for this `ptr` and its `T`; the memory is initialised,
/// valid for reads and not written by anyone for `'a`.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, r: &Region) -> &'a [T] {
    // SAFETY: `region` checked non-null, aligned and `len * size_of::<T>() <= isize::MAX`
    // without wrapping; `r.bytes / size_of::<T>()` is that `len` (or 0 for zero-sized T,
    // never used here). Validity, initialisation and no writers are the caller's contract.
    unsafe { core::slice::from_raw_parts(ptr, r.bytes / size_of::<T>().max(1)) }
}

/// An exclusive slice over a checked region.
///
/// # Safety
/// As [`slice`], and no other reference to the memory exists for `'a` ([`disjoint`]
/// checked the regions of one call against each other).
pub(crate) unsafe fn slice_mut<'a, T>(ptr: *mut T, r: &Region) -> &'a mut [T] {
    // SAFETY: as in `slice`; exclusiveness is the caller's contract, checked among this
    // call's regions by `disjoint`.
    unsafe { core::slice::from_raw_parts_mut(ptr, r.bytes / size_of::<T>().max(1)) }
}
