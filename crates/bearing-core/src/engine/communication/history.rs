//! The states (and rates) of the last steps, for delayed values: a ring buffer over step
//! ends, read at a step end or, between two, by the cubic Hermite interpolant that RK4's
//! dense output uses (`docs/communication.md`). Before `t = 0` the initial state holds.

use crate::error::Result;
use crate::memory::{bytes_of, ensure_available, try_filled};

/// The ring buffer of the last `capacity` step ends.
#[derive(Debug)]
pub(super) struct History {
    len: usize,
    capacity: usize,
    y0: Vec<f64>,
    y: Vec<f64>,
    /// The rates at the step ends, when interpolated (without sampling).
    f: Vec<f64>,
    /// The newest step stored.
    newest: Option<usize>,
}

impl History {
    /// Room for `capacity` step ends of a state of length `y0.len()`, with their rates when
    /// `with_rates`; refused before allocating when it does not fit in memory.
    pub(super) fn new(y0: &[f64], capacity: usize, with_rates: bool) -> Result<Self> {
        let len = y0.len();
        let field = "communication.delay";
        let count = capacity
            .saturating_mul(len)
            .saturating_mul(1 + with_rates as usize);
        ensure_available(field, bytes_of(field, count, 8)?)?;
        Ok(History {
            len,
            capacity,
            y0: y0.to_vec(),
            y: try_filled(capacity.saturating_mul(len), 0.0, field)?,
            f: if with_rates {
                try_filled(capacity.saturating_mul(len), 0.0, field)?
            } else {
                Vec::new()
            },
            newest: None,
        })
    }

    /// Stores step end `m` (the next after the newest): its state and, when kept, rate.
    pub(super) fn push(&mut self, m: usize, y: &[f64], f: Option<&[f64]>) {
        debug_assert!(self.newest.map_or(m == 0, |n| m == n + 1), "steps in order");
        let at = (m % self.capacity) * self.len;
        self.y[at..at + self.len].copy_from_slice(y);
        if let Some(f) = f {
            self.f[at..at + self.len].copy_from_slice(f);
        }
        self.newest = Some(m);
    }

    /// The state at step end `m` (stored, or the initial state for `m <= 0`).
    pub(super) fn state(&self, m: i64) -> &[f64] {
        if m <= 0 {
            return &self.y0;
        }
        let m = m as usize;
        debug_assert!(
            self.newest.is_some_and(|n| m <= n && n - m < self.capacity),
            "step {m} is in the history"
        );
        let at = (m % self.capacity) * self.len;
        &self.y[at..at + self.len]
    }

    /// The state at step time `x` (`t / dt`) into `out`: the initial state up to 0, a stored
    /// step end exactly, the Hermite interpolant between two.
    pub(super) fn at(&self, x: f64, dt: f64, out: &mut [f64]) {
        if x <= 0.0 {
            out.copy_from_slice(&self.y0);
            return;
        }
        let m = x.floor();
        let theta = x - m;
        let m = m as usize;
        if theta == 0.0 {
            out.copy_from_slice(self.state(m as i64));
            return;
        }
        let (a, b) = (self.slot(m), self.slot(m + 1));
        let (ya, yb) = (&self.y[a..a + self.len], &self.y[b..b + self.len]);
        let (fa, fb) = (&self.f[a..a + self.len], &self.f[b..b + self.len]);
        let s = 1.0 - theta;
        let h00 = (1.0 + 2.0 * theta) * s * s;
        let h10 = theta * s * s * dt;
        let h01 = theta * theta * (3.0 - 2.0 * theta);
        let h11 = theta * theta * (theta - 1.0) * dt;
        super::elementwise(out, |start, chunk| {
            let r = start..start + chunk.len();
            let (ya, fa, yb, fb) = (&ya[r.clone()], &fa[r.clone()], &yb[r.clone()], &fb[r]);
            for c in 0..chunk.len() {
                chunk[c] = h00 * ya[c] + h10 * fa[c] + h01 * yb[c] + h11 * fb[c];
            }
        });
    }

    /// Where step end `m` is stored; step 0 is stored like any other (its rate is known
    /// only once the run has started).
    fn slot(&self, m: usize) -> usize {
        debug_assert!(
            self.newest.is_some_and(|n| m <= n && n - m < self.capacity),
            "step {m} is in the history"
        );
        (m % self.capacity) * self.len
    }
}
