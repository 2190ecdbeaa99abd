//! What the scaling examples and the heap-trim test share: this process's memory as Linux
//! reports it.

/// A field of `/proc/self/status` given in kB (`"VmRSS"`, `"VmHWM"`, ...), in MB; NaN where
/// there is no such file (not Linux) or field.
pub fn status_mb(field: &str) -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.strip_prefix(field).is_some_and(|r| r.starts_with(':')))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1e3)
}
