//! The extension's allocator: the system allocator, with large blocks (≥ 4 MiB, such as
//! the output buffers of long dense runs) advised for transparent huge pages, as numpy
//! does for its own large arrays. Writing a fresh 48 MB buffer then takes a few dozen
//! huge-page faults instead of some twelve thousand 4 KiB ones.

use std::alloc::{GlobalAlloc, Layout, System};

const LARGE: usize = 4 << 20;
const HUGE_PAGE: usize = 2 << 20;

pub struct HugePageHint;

/// Advises the whole 2 MiB pages inside `[p, p + size)` for huge pages (Linux only; a
/// failed or unsupported advice is harmless).
fn advise(p: *mut u8, size: usize) {
    #[cfg(target_os = "linux")]
    {
        let start = (p as usize).div_ceil(HUGE_PAGE) * HUGE_PAGE;
        let end = (p as usize + size) / HUGE_PAGE * HUGE_PAGE;
        if end > start {
            // SAFETY: the range lies inside a block this allocator just handed out;
            // madvise(MADV_HUGEPAGE) changes no contents, only how pages are backed.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (p, size, HUGE_PAGE);
}

// SAFETY: every call is forwarded to the system allocator unchanged; `advise` only adds
// a hint on memory of the returned block.
unsafe impl GlobalAlloc for HugePageHint {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() && layout.size() >= LARGE {
            advise(p, layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() && new_size >= LARGE {
            advise(q, new_size);
        }
        q
    }
}
