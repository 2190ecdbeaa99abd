//! Giving the set-up's freed heap back to the operating system before a long run.
//!
//! glibc raises its mmap threshold each time a large block is freed (up to 32 MiB), so the
//! multigrid's later work vectors (16 MB each at 10^6 agents) come from the heap, and after
//! the target solve that free heap stays resident. The time loop never reuses
//! them: its buffers are larger than any threshold and are mapped on their own.
//! `malloc_trim(0)` hands those free pages back, the ones inside the heap too (glibc >= 2.8),
//! as long-running Python workers do (Dask's memory trimming). It changes no allocator
//! setting. Elsewhere than on glibc it is not needed and nothing is done.

/// Runs from this many followers trim after the set-up; trimming walks the heap once, which is
/// small beside the set-up of a run of that size.
pub const TRIM_FOLLOWERS: usize = 100_000;

/// Returns the heap's free pages to the operating system; tells whether any were.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
pub fn return_freed_memory() -> bool {
    // SAFETY: `malloc_trim` has no preconditions; it only releases memory that no
    // allocation uses, under the allocator's own lock.
    unsafe { libc::malloc_trim(0) != 0 }
}

/// Returns the heap's free pages to the operating system; tells whether any were.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn return_freed_memory() -> bool {
    false
}
