//! The system allocator, asking Linux for transparent huge pages behind
//! every block of [`LARGE`] bytes or more.
//!
//! A render keeps 40–60 bytes a fragment (positions, the value columns its
//! batch takes as inputs, outputs) and the image. On 4 KiB pages, faulting
//! those pages in and unmapping them cost a third of a one-thread render's
//! time, and the unmapping at exit is serial. With `transparent_hugepage` in `madvise` mode (Debian's
//! default) the kernel backs a region with 2 MiB pages only where asked to;
//! this allocator asks, for large blocks only, so small ones stay as dense
//! as before. Elsewhere (other systems, `never` mode) it is the system
//! allocator unchanged. [`reuse_freed_memory`] has glibc keep freed blocks
//! for reuse. Nothing here changes what the program computes.

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks this large or larger are advised, over the whole aligned huge
/// pages they hold (a block of twice this always holds one).
pub const LARGE: usize = 2 << 20;

/// The system allocator with huge-page advice for large blocks.
pub struct HugePages;

#[allow(unsafe_code)]
// SAFETY: every method forwards to `System` with the caller's arguments and
// returns its result unchanged; the only addition is `advise`, which tells
// the kernel how to back pages the block already owns and touches no memory.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded as is (the caller upholds `alloc`'s contract).
        let p = unsafe { System.alloc(layout) };
        advise(p, layout.size());
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded as is. A large calloc of fresh memory is
        // untouched pages, so the advice takes effect at their first write
        // (one that reuses a freed block, `reuse_freed_memory`, glibc zeroes).
        let p = unsafe { System.alloc_zeroed(layout) };
        advise(p, layout.size());
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as is.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded as is. A growing vector lands here: the pages it
        // had stay as they were, the new ones are advised.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        advise(p, new_size);
        p
    }
}

/// Asks for huge pages behind the whole aligned 2 MiB pages of `[p, p + len)`,
/// when `len` is at least [`LARGE`]. Advice only: a refusal changes nothing.
#[cfg(target_os = "linux")]
fn advise(p: *mut u8, len: usize) {
    const HUGE_PAGE: usize = 2 << 20;
    if p.is_null() || len < LARGE {
        return;
    }
    let start = (p as usize).next_multiple_of(HUGE_PAGE);
    let end = (p as usize + len) / HUGE_PAGE * HUGE_PAGE;
    if end > start {
        #[allow(unsafe_code)]
        // SAFETY: the range lies inside a block the allocator just handed
        // out; MADV_HUGEPAGE changes how its pages are backed, never their
        // contents, and its result (refused where THP is off) is ignored.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_: *mut u8, _: usize) {}

/// Asks glibc's malloc to keep freed blocks of up to 32 MiB for reuse
/// instead of handing them back to the kernel: blocks that large come from
/// the heap rather than from a mapping of their own, and the heap is never
/// trimmed. A fresh page costs its fault and the kernel's zeroing (1.6 GB/s
/// on this class of machine, and poorly on two threads at once), a reused
/// one a memset (30 GB/s). Call it before the first large allocation; it is
/// a no-op off glibc. Nothing here changes what the program computes.
pub fn reuse_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // glibc caps the mmap threshold at half its 64 MiB heap size.
        const THRESHOLD: libc::c_int = 32 << 20;
        #[allow(unsafe_code)]
        // SAFETY: mallopt only sets allocator parameters; both are valid
        // values for these parameters, and a refusal (0) changes nothing.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, THRESHOLD);
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOCATOR: HugePages = HugePages;

    /// Large and small blocks, zeroed or not, grown and shrunk across
    /// [`LARGE`], keep their contents.
    #[test]
    fn blocks_keep_their_contents_across_sizes() {
        let zeroed = vec![0u32; (LARGE / 4) * 3];
        assert!(zeroed.iter().all(|&x| x == 0));
        let mut v: Vec<u64> = Vec::new();
        for i in 0..(3 * LARGE / 8) as u64 {
            v.push(i.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        }
        assert!(v.iter().enumerate().all(|(i, &x)| x == (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)));
        v.truncate(100);
        v.shrink_to_fit();
        assert_eq!(v[99], 99u64.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let small: Vec<u8> = (0..=255).collect();
        assert_eq!(small.iter().map(|&b| b as u32).sum::<u32>(), 255 * 128);
    }

    /// With freed blocks kept for reuse, a zeroed block that takes the
    /// memory of a freed one is still all zeros, at every size up to the
    /// 32 MiB threshold and past it.
    #[test]
    fn reused_blocks_come_back_zeroed() {
        reuse_freed_memory();
        for size in [LARGE, 5 << 20, 31 << 20, 40 << 20] {
            let dirty = vec![0xa5u8; size];
            assert_eq!(dirty[size - 1], 0xa5);
            drop(dirty);
            let zeroed = vec![0u8; size - 4096];
            assert!(zeroed.iter().all(|&b| b == 0), "{size}");
        }
    }
}
