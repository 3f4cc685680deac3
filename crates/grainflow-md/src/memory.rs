//! The engine's large arrays (per cell: list heads, potential, open-block integrals; per
//! particle: records, event tree) on transparent huge pages where the kernel offers them.
//!
//! Why: a box of 1e5 disks holds ~200 MB of per-cell arrays that every event touches at
//! random places; on 4 KiB pages nearly every such touch also misses the TLB (its reach is
//! a few MB), on 2 MiB pages almost none does. Linux's default policy is often "madvise"
//! (huge pages only where asked for), so the engine asks. It is advice: where it is
//! refused or unsupported nothing changes but the speed.

/// Arrays below this size stay on ordinary pages (a huge page would be mostly empty).
const HUGE_PAGE: usize = 2 << 20;

/// `n` copies of `value` in a fresh allocation advised onto huge pages before its first
/// touch (so the kernel can back it with huge pages at the first fault).
pub(crate) fn filled<T: Clone>(n: usize, value: T) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(n);
    advise_huge(v.as_mut_ptr().cast(), n * std::mem::size_of::<T>());
    v.resize(n, value);
    v
}

/// A copy of `values` on huge pages (see `filled`).
pub(crate) fn copied<T: Clone>(values: &[T]) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(values.len());
    advise_huge(v.as_mut_ptr().cast(), std::mem::size_of_val(values));
    v.extend_from_slice(values);
    v
}

#[cfg(target_os = "linux")]
fn advise_huge(ptr: *mut u8, len: usize) {
    if len < HUGE_PAGE {
        return;
    }
    const PAGE: usize = 4096;
    let start = (ptr as usize).div_ceil(PAGE) * PAGE;
    let end = (ptr as usize + len) / PAGE * PAGE;
    if end > start {
        // SAFETY: [start, end) lies inside the allocation just made (page-rounded inwards);
        // MADV_HUGEPAGE only changes how the kernel backs it, never its contents. The
        // result is ignored on purpose: refused advice leaves ordinary pages.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_ptr: *mut u8, _len: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filled_and_copied_arrays_hold_their_values() {
        let a = filled(3 << 20, 7u32);
        assert!(a.len() == 3 << 20 && a.iter().all(|&v| v == 7));
        let b = copied(&a[..1000]);
        assert_eq!(b, a[..1000].to_vec());
        assert!(filled(0, 1.0f64).is_empty());
    }
}
