//! Allocations whose size the user controls: reserved fallibly, and checked against the
//! memory the process can actually get, so that a request too large is an error
//! ([`CoreError::OutOfMemory`]) instead of an abort of the host process.
//!
//! Rust aborts when an infallible allocation fails (`Vec::with_capacity`, `vec![0.0; n]`,
//! `DMatrix::zeros`); under `ulimit -v` that is the process's end. `Vec::try_reserve_exact`
//! returns the failure instead. On Linux with overcommit an allocation larger than the
//! free memory may also succeed and the process be killed later when it touches the pages,
//! so a request above [`CHECKED_BYTES`] is first compared with [`available_bytes`]: the
//! least of `MemAvailable` (`/proc/meminfo`), the address-space and data-segment limits
//! (`/proc/self/limits`) less what the process already uses (`/proc/self/status`), and the
//! cgroup's `memory.max` less its `memory.current`. No crate reads these; they are a few
//! lines of text each.

use crate::error::{CoreError, Result};
use nalgebra::DMatrix;

/// Requests from this size on are compared with [`available_bytes`] before reserving (the
/// files are read once a request; small buffers are not worth the reads).
pub const CHECKED_BYTES: usize = 64 << 20;

/// The error for `bytes` that could not be had for `field`.
pub fn out_of_memory(field: &str, bytes: usize, available: Option<u64>) -> CoreError {
    CoreError::OutOfMemory {
        field: field.to_string(),
        bytes,
        available,
    }
}

/// `count` elements of `size` bytes, or the error naming `field` when that overflows.
pub fn bytes_of(field: &str, count: usize, size: usize) -> Result<usize> {
    count
        .checked_mul(size)
        .ok_or_else(|| out_of_memory(field, usize::MAX, available_bytes()))
}

/// Refuses `bytes` for `field` when the process cannot get them (checked from
/// [`CHECKED_BYTES`] on; where nothing is known, only the reservation itself can fail).
pub fn ensure_available(field: &str, bytes: usize) -> Result<()> {
    if bytes < CHECKED_BYTES {
        return Ok(());
    }
    match available_bytes() {
        Some(avail) if bytes as u64 > avail => Err(out_of_memory(field, bytes, Some(avail))),
        _ => Ok(()),
    }
}

/// Reserves room for `additional` more elements in `v`, exactly, or the error naming
/// `field`.
pub fn try_reserve<T>(v: &mut Vec<T>, additional: usize, field: &str) -> Result<()> {
    let bytes = bytes_of(field, additional, std::mem::size_of::<T>().max(1))?;
    ensure_available(field, bytes)?;
    v.try_reserve_exact(additional)
        .map_err(|_| out_of_memory(field, bytes, available_bytes()))
}

/// [`try_reserve`] for a caller that has already compared the total of several buffers with
/// what the process can get ([`ensure_available`]): the allocation alone, fallibly.
pub fn try_reserve_checked<T>(v: &mut Vec<T>, additional: usize, field: &str) -> Result<()> {
    v.try_reserve_exact(additional).map_err(|_| {
        let bytes = additional.saturating_mul(std::mem::size_of::<T>().max(1));
        out_of_memory(field, bytes, available_bytes())
    })
}

/// An empty vector with room for `n` elements, or the error naming `field`.
pub fn try_with_capacity<T>(n: usize, field: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    try_reserve(&mut v, n, field)?;
    Ok(v)
}

/// `n` copies of `value`, or the error naming `field`.
pub fn try_filled<T: Clone>(n: usize, value: T, field: &str) -> Result<Vec<T>> {
    let mut v = try_with_capacity(n, field)?;
    v.resize(n, value);
    Ok(v)
}

/// A `rows x cols` matrix of zeros, or the error naming `field`.
pub fn try_zeros(rows: usize, cols: usize, field: &str) -> Result<DMatrix<f64>> {
    let n = rows
        .checked_mul(cols)
        .ok_or_else(|| out_of_memory(field, usize::MAX, available_bytes()))?;
    Ok(DMatrix::from_vec(rows, cols, try_filled(n, 0.0, field)?))
}

/// The bytes this process can still allocate, as far as the system says: the least of the
/// free memory, the room left under `RLIMIT_AS` and `RLIMIT_DATA`, and the room left in the
/// cgroup. `None` where none of these can be read (not Linux).
pub fn available_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok();
    let used = |key: &str| status.as_deref().and_then(|s| kib_field(s, key));
    let mut avail: Option<u64> = None;
    let mut take = |v: u64| avail = Some(avail.map_or(v, |a| a.min(v)));
    if let Some(free) = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| kib_field(&s, "MemAvailable:"))
    {
        take(free);
    }
    if let Ok(limits) = std::fs::read_to_string("/proc/self/limits") {
        for (name, used_key) in [
            ("Max address space", "VmSize:"),
            ("Max data size", "VmData:"),
        ] {
            if let Some(limit) = soft_limit(&limits, name) {
                take(limit.saturating_sub(used(used_key).unwrap_or(0)));
            }
        }
    }
    if let Some(room) = cgroup_room() {
        take(room);
    }
    avail
}

/// A `Key:   123 kB` line of `/proc/meminfo` or `/proc/self/status`, in bytes.
fn kib_field(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kib: u64 = line[key.len()..].split_whitespace().next()?.parse().ok()?;
    kib.checked_mul(1024)
}

/// The soft limit of a `/proc/self/limits` row (`Max address space  unlimited  unlimited
/// bytes`), in bytes; `None` when unlimited or absent.
fn soft_limit(limits: &str, name: &str) -> Option<u64> {
    let line = limits.lines().find(|l| l.starts_with(name))?;
    line[name.len()..].split_whitespace().next()?.parse().ok()
}

/// `memory.max - memory.current` of this process's cgroup (v2), when it has a limit.
fn cgroup_room() -> Option<u64> {
    let cgroup = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let path = cgroup.lines().find_map(|l| l.strip_prefix("0::"))?;
    let dir = format!("/sys/fs/cgroup{}", path.trim_end());
    let read = |f: &str| -> Option<u64> {
        std::fs::read_to_string(format!("{dir}/{f}"))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    let max = read("memory.max")?; // "max" (no limit) does not parse
    Some(max.saturating_sub(read("memory.current").unwrap_or(0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_proc_formats() {
        let status = "Name:\tpython\nVmSize:\t  123456 kB\nVmData:\t    2048 kB\n";
        assert_eq!(kib_field(status, "VmSize:"), Some(123_456 * 1024));
        assert_eq!(kib_field(status, "VmData:"), Some(2048 * 1024));
        assert_eq!(kib_field(status, "VmRSS:"), None);
        let limits = "Limit                     Soft Limit           Hard Limit           Units\n\
                      Max data size             unlimited            unlimited            bytes\n\
                      Max address space         4294967296           unlimited            bytes\n";
        assert_eq!(soft_limit(limits, "Max address space"), Some(4 << 30));
        assert_eq!(soft_limit(limits, "Max data size"), None);
    }

    #[test]
    fn an_impossible_request_is_an_error_naming_the_field() {
        // more than any address space: the overflow of the byte count, then the reservation
        match try_filled(usize::MAX / 4, 0.0f64, "q") {
            Err(CoreError::OutOfMemory { field, .. }) => assert_eq!(field, "q"),
            other => panic!("expected OutOfMemory, got {:?}", other.map(|v| v.len())),
        }
        match try_zeros(1 << 40, 1 << 20, "B") {
            Err(CoreError::OutOfMemory { field, bytes, .. }) => {
                assert_eq!(field, "B");
                assert_eq!(bytes, 8usize << 60);
            }
            other => panic!("expected OutOfMemory, got {:?}", other.map(|m| m.len())),
        }
        // a request within reach is served
        assert_eq!(try_zeros(3, 4, "small").unwrap(), DMatrix::zeros(3, 4));
    }

    #[test]
    fn available_memory_is_known_on_linux_and_bounds_a_request() {
        if cfg!(target_os = "linux") {
            let avail = available_bytes().expect("/proc/meminfo is readable");
            assert!(avail > 0);
            // twice what is available is refused before any reservation
            let too_much = usize::try_from(avail.saturating_mul(2)).unwrap_or(usize::MAX);
            assert!(matches!(
                ensure_available("samples", too_much),
                Err(CoreError::OutOfMemory { .. })
            ));
        }
    }
}
