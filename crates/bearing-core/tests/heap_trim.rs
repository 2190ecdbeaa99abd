//! `heap::return_freed_memory` gives freed heap back to the operating system. Its own test
//! binary, so that no other test allocates while the resident memory is compared.

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[path = "../examples/support/mod.rs"]
mod support;

/// Memory a process has freed stays resident until trimmed: 48 blocks of 1 MiB from the
/// heap (below the mmap threshold once a larger block has been freed), all freed but the
/// last, are given back.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn trimming_gives_freed_heap_back() {
    // the examples' `/proc/self/status` reader, in kB
    let rss_kb = || support::status_mb("VmRSS") * 1e3;
    // freeing a 16 MiB mapped block raises glibc's mmap threshold to 16 MiB
    drop(std::hint::black_box(vec![1u8; 16 << 20]));
    let mut blocks: Vec<Vec<u8>> = (0..48)
        .map(|_| std::hint::black_box(vec![1u8; 1 << 20]))
        .collect();
    // the last block stays, so that the freed ones are not at the top of the heap (where
    // `free` itself would give them back)
    let last = blocks.pop();
    drop(blocks);
    let before = rss_kb();
    bearing_core::engine::heap::return_freed_memory();
    let after = rss_kb();
    assert!(before - after > 40.0 * 1024.0, "{before} -> {after} kB");
    drop(last);
}
