//! Giving the set-up's freed heap back to the operating system before a long run.
//!
//! glibc raises its mmap threshold each time a large block is freed (up to 32 MiB), so the
//! multigrid's later work vectors (16 MB each at 10^6 agents) come from the heap, and after
//! the target solve a few hundred MB of free heap stay resident. The time loop never reuses
//! them: its buffers are larger than any threshold and are mapped on their own.
//! `malloc_trim(0)` hands those free pages back, the ones inside the heap too (glibc >= 2.8),
//! as long-running Python workers do (Dask's memory trimming). It changes no allocator
//! setting. Elsewhere than on glibc it is not needed and nothing is done.

/// Runs from this many followers trim after the set-up; trimming walks the heap once (a few
/// milliseconds), nothing next to a run of that size.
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

#[cfg(test)]
mod tests {
    /// Memory a process has freed is resident until trimmed: 48 blocks of 1 MiB from the heap
    /// (below the mmap threshold once a larger block has been freed), all freed but the
    /// last, are given back.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn trimming_gives_freed_heap_back() {
        fn rss_kb() -> f64 {
            let status = std::fs::read_to_string("/proc/self/status").unwrap();
            let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
            line.split_whitespace().nth(1).unwrap().parse().unwrap()
        }
        // freeing a 16 MiB mapped block raises the mmap threshold to 16 MiB
        drop(std::hint::black_box(vec![1u8; 16 << 20]));
        let blocks: Vec<Vec<u8>> = (0..48)
            .map(|_| std::hint::black_box(vec![1u8; 1 << 20]))
            .collect();
        let (mut blocks, keep) = (blocks, Vec::<u8>::with_capacity(4096));
        let last = blocks.pop();
        drop(blocks);
        let before = rss_kb();
        super::return_freed_memory();
        let after = rss_kb();
        // other tests allocate concurrently: ask for half of the 47 MiB freed
        assert!(before - after > 23.0 * 1024.0, "{before} -> {after} kB");
        drop((last, keep));
    }
}
