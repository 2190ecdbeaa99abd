//! The engine's size limits and the layout stride: the ground floor that the paper's objects,
//! the models and the engine all read, so that no import runs back up.

/// Largest space dimension the fixed-size stack buffers of the right-hand side hold.
pub const MAX_DIM: usize = 16;
/// Largest leader-system dimension `w` the fixed-size stack buffers hold.
pub const MAX_LEADER_STATE: usize = 16;
/// Largest number of parameters of one model the stack buffers hold.
pub const MAX_PARAMS: usize = 64;
/// Largest regressor (`d x r` entries) the stack buffers hold.
pub const MAX_REGRESSOR: usize = 64;

/// Values in one agent's record of a stage state in dimensions `d` and `w`: `q`, `qd`, then
/// `eta_hat`. The one definition of the layout's stride, which the scenario's size limit
/// also reads (record offsets are u32).
#[inline(always)]
pub const fn record_len(d: usize, w: usize) -> usize {
    2 * d + w
}
