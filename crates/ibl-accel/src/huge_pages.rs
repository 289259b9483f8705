//! Arrays backed by 2 MiB transparent huge pages where the OS allows it, filled once while
//! the BVH is built and shared read-only after.
//!
//! Traversal of a million-triangle scene touches ~60 MB of nodes and triangles in random
//! order; with 4 KiB pages nearly every node visit misses the TLB. Linux here runs THP in
//! `madvise` mode, and a plain `Vec` is never advised, so large arrays are allocated 2 MiB
//! aligned and `madvise(MADV_HUGEPAGE)`d before they are first written (the pages are then
//! faulted in as huge pages). Elsewhere this is an ordinary allocation.

use std::alloc::{Layout, alloc, dealloc, handle_alloc_error};
use std::ops::Deref;
use std::ptr::NonNull;

const HUGE_PAGE: usize = 2 << 20;

/// A fixed-length array of `Copy` values, huge-page backed when it is at least 2 MiB.
/// Shared read-only once built (the `Accel` hands out only `&`).
pub(crate) struct HugeSlice<T: Copy> {
    ptr: NonNull<T>,
    len: usize,
    layout: Option<Layout>,
}

// SAFETY: HugeSlice owns its elements like a Box<[T]>; it is immutable after construction.
unsafe impl<T: Copy + Send> Send for HugeSlice<T> {}
// SAFETY: as above, shared access only reads.
unsafe impl<T: Copy + Sync> Sync for HugeSlice<T> {}

impl<T: Copy> HugeSlice<T> {
    /// Builds the array from exactly `len` items of `items`.
    pub(crate) fn from_iter(len: usize, items: impl IntoIterator<Item = T>) -> Self {
        let empty = HugeSlice::<T>::uninit(len);
        let mut n = 0;
        for item in items.into_iter().take(len) {
            // SAFETY: n < len, inside the allocation.
            unsafe { empty.ptr.as_ptr().add(n).write(item) };
            n += 1;
        }
        assert_eq!(n, len, "HugeSlice::from_iter: iterator too short");
        empty
    }

    /// Builds the array `[f(0), f(1), …, f(len − 1)]`, on the current rayon pool.
    pub(crate) fn from_fn_par(len: usize, f: impl Fn(usize) -> T + Sync) -> Self
    where
        T: Send,
    {
        use rayon::prelude::*;
        let empty = HugeSlice::<T>::uninit(len);
        let base: *mut std::mem::MaybeUninit<T> = empty.ptr.as_ptr().cast();
        // SAFETY: the allocation holds `len` Ts; MaybeUninit needs no initialisation.
        let slots = unsafe { std::slice::from_raw_parts_mut(base, len) };
        const CHUNK: usize = 4096;
        slots
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| {
                for (i, slot) in chunk.iter_mut().enumerate() {
                    slot.write(f(c * CHUNK + i));
                }
            });
        // Every slot was written above.
        empty
    }

    /// The allocation for `len` elements, not yet written (callers write all of them before
    /// the slice is read).
    fn uninit(len: usize) -> Self {
        let size = len
            .checked_mul(size_of::<T>())
            .expect("array size overflows");
        if size == 0 {
            return HugeSlice {
                ptr: NonNull::dangling(),
                len,
                layout: None,
            };
        }
        let align = if size >= HUGE_PAGE {
            HUGE_PAGE
        } else {
            align_of::<T>()
        };
        let layout = Layout::from_size_align(size, align).expect("bad layout");
        // SAFETY: size > 0.
        let raw = unsafe { alloc(layout) } as *mut T;
        let Some(ptr) = NonNull::new(raw) else {
            handle_alloc_error(layout)
        };
        if size >= HUGE_PAGE {
            advise_huge(ptr.as_ptr() as *mut u8, size);
        }
        HugeSlice {
            ptr,
            len,
            layout: Some(layout),
        }
    }
}

impl<T: Copy> Deref for HugeSlice<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        // SAFETY: ptr is valid for len initialised elements (or dangling with len·size 0).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> std::ops::DerefMut for HugeSlice<T> {
    /// For filling in place while building (the BVH nodes are written in tree order, not in
    /// one pass, and a second full-size staging array would raise the peak memory).
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`, and `&mut self` is unique.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> Drop for HugeSlice<T> {
    fn drop(&mut self) {
        if let Some(layout) = self.layout {
            // SAFETY: allocated in from_iter with this layout; T: Copy needs no drop.
            unsafe { dealloc(self.ptr.as_ptr() as *mut u8, layout) };
        }
    }
}

#[cfg(target_os = "linux")]
fn advise_huge(ptr: *mut u8, size: usize) {
    const MADV_HUGEPAGE: i32 = 14;
    // SAFETY: the declaration is madvise(2)'s from <sys/mman.h>, `int madvise(void *addr,
    // size_t length, int advice)`, with C types of the same size on Linux (x86-64, aarch64).
    unsafe extern "C" {
        fn madvise(addr: *mut u8, len: usize, advice: i32) -> i32;
    }
    // SAFETY: ptr is page aligned and the range lies inside our allocation (rounded up to
    // whole 4 KiB pages, which the allocation's pages cover). The advice is only a hint, so
    // a failure is ignored.
    unsafe { madvise(ptr, size.next_multiple_of(4096), MADV_HUGEPAGE) };
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_ptr: *mut u8, _size: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_its_items() {
        let small = HugeSlice::from_iter(5, (0..5u32).map(|i| i * 3));
        assert_eq!(&*small, &[0, 3, 6, 9, 12]);
        let big = HugeSlice::from_iter(1 << 20, 0..(1u32 << 20));
        assert_eq!(big.len(), 1 << 20);
        assert!(big.iter().enumerate().all(|(i, &v)| v == i as u32));
        assert_eq!(big.as_ptr() as usize % HUGE_PAGE, 0);
        let empty: HugeSlice<u64> = HugeSlice::from_iter(0, []);
        assert!(empty.is_empty());
    }
}
