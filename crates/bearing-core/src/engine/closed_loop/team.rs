//! The threads of one parallel RK4 step: phases of blocks, claimed as they come.
//!
//! A step is five phases (packing the state, then four stages), each a set of independent
//! blocks of followers, and a phase reads what the one before it wrote. Forking and joining
//! every phase through rayon on fixed halves leaves each stage waiting for its slower half,
//! and a thread that the host takes away for a while holds up the other. Here the threads
//! of the pool join the step once. Each claims the blocks of its own contiguous share of the
//! open phase (the same share in every phase, so that it mostly works on what it wrote the
//! phase before, in its own caches), then what is left of the others' shares; the thread
//! that started the step opens the next phase once every block of this one is done, and the
//! others spin until it does. No thread waits to be woken, and a thread the host takes away
//! only leaves more blocks to the others.
//!
//! Nothing waits for a helper to arrive: the starting thread claims blocks like the others,
//! so a step whose helpers never get a thread (the pool busy elsewhere) runs on the
//! starting thread alone, and the scope then runs the late helpers, which find nothing
//! left. Results do not depend on who ran a block.

// Under `--cfg loom` the protocol's atomics, spins and yields are loom's, so that the model
// test below explores every interleaving and every weak-memory outcome it allows.
#[cfg(loom)]
use loom::{
    hint::spin_loop,
    sync::atomic::{AtomicBool, AtomicUsize, Ordering},
    thread::yield_now,
};
use std::marker::PhantomData;
#[cfg(not(loom))]
use std::{
    hint::spin_loop,
    sync::atomic::{AtomicBool, AtomicUsize, Ordering},
    thread::yield_now,
};

/// A buffer that the blocks of a phase write in disjoint parts and the next phase reads
/// whole. The phases' order, kept by [`run`], is what makes this sound; the borrow checker
/// cannot see it, hence the raw pointer.
pub(super) struct Shared<'a> {
    ptr: *mut f64,
    len: usize,
    _buffer: PhantomData<&'a mut [f64]>,
}

// SAFETY: a `Shared` is a `&mut [f64]` whose parts are handed out by `part` and `whole`,
// whose callers promise that no two live references overlap unless both are shared; `f64`
// is `Send` and `Sync`.
#[allow(unsafe_code)]
unsafe impl Send for Shared<'_> {}
#[allow(unsafe_code)]
unsafe impl Sync for Shared<'_> {}

#[allow(unsafe_code)]
impl<'a> Shared<'a> {
    pub(super) fn len(&self) -> usize {
        self.len
    }

    pub(super) fn new(buffer: &'a mut [f64]) -> Self {
        Shared {
            ptr: buffer.as_mut_ptr(),
            len: buffer.len(),
            _buffer: PhantomData,
        }
    }

    /// Entries `range`, to write.
    ///
    /// # Safety
    /// While the result lives, no other reference to any of these entries may live: the
    /// entries belong to one block of the open phase (or to the leaders' part), and the
    /// result is dropped before the block is reported done.
    pub(super) unsafe fn part(&self, range: std::ops::Range<usize>) -> &'a mut [f64] {
        assert!(
            range.start <= range.end && range.end <= self.len,
            "part of a buffer"
        );
        // SAFETY: in bounds (checked above); exclusive by the caller's promise.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }

    /// The whole buffer, to read.
    ///
    /// # Safety
    /// While the result lives, nothing may write the buffer: it was written by an earlier
    /// phase, and the open phase writes other buffers.
    pub(super) unsafe fn whole(&self) -> &'a [f64] {
        // SAFETY: the buffer's own extent; no writer by the caller's promise.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

/// One counter on a cache line of its own: the threads bump each other's counters only
/// when stealing.
#[repr(align(128))]
struct Padded(AtomicUsize);

/// Where the threads of one step are.
struct Progress {
    members: usize,
    blocks: usize,
    /// The phase whose blocks may be claimed; earlier phases are done.
    open: AtomicUsize,
    /// Per phase and member: the next block of the member's share (the counter may run past
    /// the share's end).
    next: Vec<Padded>,
    /// Per phase: the blocks done.
    done: Vec<Padded>,
    /// A block or the starting thread panicked: everyone stops waiting.
    poisoned: AtomicBool,
}

/// Sets [`Progress::poisoned`] when the thread holding it unwinds.
struct PoisonOnPanic<'a>(&'a AtomicBool);

impl Drop for PoisonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Release);
        }
    }
}

impl Progress {
    /// The blocks of member `m`: a contiguous share, the same in every phase, so that a
    /// thread keeps working on the entries (and mostly the neighbours) it wrote the phase
    /// before, in its own caches.
    fn share(&self, m: usize) -> usize {
        m * self.blocks / self.members
    }

    /// Spins (then yields: there may be more threads than cores) until `ready`.
    fn wait(&self, ready: impl Fn() -> bool) {
        let mut spins = 0u32;
        while !ready() {
            assert!(
                !self.poisoned.load(Ordering::Acquire),
                "another thread of the step panicked"
            );
            if spins < 1 << 12 {
                spin_loop();
                spins += 1;
            } else {
                yield_now();
            }
        }
    }

    /// Member `me` claims and runs blocks of `phase`: its own share in order, then what is
    /// left of the others'.
    fn claim(&self, phase: usize, me: usize, block: &(impl Fn(usize, usize) + Sync)) {
        for m in (me..self.members).chain(0..me) {
            let (next, end) = (&self.next[phase * self.members + m].0, self.share(m + 1));
            loop {
                let b = next.fetch_add(1, Ordering::Relaxed);
                if b >= end {
                    break;
                }
                block(phase, b);
                // Release: what the block wrote is seen by whoever sees it done.
                self.done[phase].0.fetch_add(1, Ordering::Release);
            }
        }
    }

    /// Helper `me`: every phase in turn, once it is open.
    fn help(&self, phases: usize, me: usize, block: &(impl Fn(usize, usize) + Sync)) {
        let _poison = PoisonOnPanic(&self.poisoned);
        for phase in 0..phases {
            self.wait(|| self.open.load(Ordering::Acquire) >= phase);
            self.claim(phase, me, block);
        }
    }
}

/// Runs `phases` phases of `blocks` blocks each on up to `members` threads of the current
/// rayon pool (the calling thread among them): `block(phase, b)` for every block, and
/// `leader(phase)` on the calling thread during each phase. Every call of a phase happens
/// after every call of the phase before it has returned.
pub(super) fn run(
    members: usize,
    (phases, blocks): (usize, usize),
    leader: impl FnMut(usize) + Send,
    block: impl Fn(usize, usize) + Sync,
) {
    let progress = Progress::new(members, phases, blocks);
    let (progress, block) = (&progress, &block);
    rayon::scope(|scope| {
        for me in 1..progress.members {
            scope.spawn(move |_| progress.help(phases, me, block));
        }
        progress.lead(phases, leader, block);
    });
}

impl Progress {
    /// The counters of a step of `phases` phases of `blocks` blocks on up to `members`
    /// threads.
    fn new(members: usize, phases: usize, blocks: usize) -> Self {
        let members = members.clamp(1, blocks.max(1));
        let mut progress = Progress {
            members,
            blocks,
            open: AtomicUsize::new(0),
            next: Vec::with_capacity(phases * members),
            done: (0..phases).map(|_| Padded(AtomicUsize::new(0))).collect(),
            poisoned: AtomicBool::new(false),
        };
        for _ in 0..phases {
            for m in 0..members {
                let first = progress.share(m);
                progress.next.push(Padded(AtomicUsize::new(first)));
            }
        }
        progress
    }

    /// The starting thread: `leader(phase)` and its share of each phase, then opens the next
    /// phase once every block of this one is done.
    fn lead(
        &self,
        phases: usize,
        mut leader: impl FnMut(usize),
        block: &(impl Fn(usize, usize) + Sync),
    ) {
        let _poison = PoisonOnPanic(&self.poisoned);
        for phase in 0..phases {
            leader(phase);
            self.claim(phase, 0, block);
            // Acquire: every block's writes are seen before the next phase opens.
            self.wait(|| self.done[phase].0.load(Ordering::Acquire) >= self.blocks);
            self.open.store(phase + 1, Ordering::Release);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::pool;

    /// Phase `p` sets entry `b` to the sum of the previous phase's entries plus `b`: any
    /// block that ran before the previous phase was complete, or twice, or not at all, shows
    /// in the result, which has a closed form.
    /// On the current pool.
    fn prefix_phases(members: usize, phases: usize, blocks: usize) -> Vec<f64> {
        let mut a = vec![0.0; blocks];
        let mut b = vec![0.0; blocks];
        let mut leader_calls = Vec::new();
        {
            let (sa, sb) = (Shared::new(&mut a), Shared::new(&mut b));
            run(
                members,
                (phases, blocks),
                |p| leader_calls.push(p),
                |p, k| {
                    let (from, to) = if p % 2 == 0 { (&sb, &sa) } else { (&sa, &sb) };
                    // SAFETY: phase p writes entry k of `to` alone and reads `from`, which
                    // only the previous phase wrote.
                    #[allow(unsafe_code)]
                    let (input, out) = unsafe { (from.whole(), to.part(k..k + 1)) };
                    let total: f64 = if p == 0 { 0.0 } else { input.iter().sum() };
                    // make the blocks' order vary between runs
                    std::thread::yield_now();
                    out[0] = total + k as f64;
                },
            );
        }
        assert_eq!(leader_calls, (0..phases).collect::<Vec<_>>());
        if phases % 2 == 1 {
            a
        } else {
            b
        }
    }

    /// The closed form of [`prefix_phases`]: `x_0[k] = k`, `x_p[k] = sum(x_{p-1}) + k`, so
    /// with `s_p = sum(x_p)` and `t = sum(k)`, `s_0 = t` and `s_p = n s_{p-1} + t`.
    fn expected(phases: usize, n: usize) -> Vec<f64> {
        let t = (n * (n - 1) / 2) as f64;
        let mut s = t;
        for _ in 1..phases - 1 {
            s = n as f64 * s + t;
        }
        (0..n).map(|k| s + k as f64).collect()
    }

    #[test]
    fn every_phase_sees_the_whole_previous_one() {
        let (phases, n) = (6, 37);
        for (threads, members) in [(1, 1), (2, 2), (4, 4), (2, 8), (3, 2), (4, 40)] {
            for _ in 0..20 {
                let got = pool(threads).install(|| prefix_phases(members, phases, n));
                assert_eq!(
                    got,
                    expected(phases, n),
                    "{threads} threads, {members} members"
                );
            }
        }
    }

    #[test]
    fn a_step_on_a_pool_busy_elsewhere_runs_on_the_calling_thread() {
        // both threads of the pool start a team at once: neither helper finds a free
        // thread until a team is finished, and both teams still finish, right
        let two = pool(2);
        for _ in 0..20 {
            let (x, y) =
                two.install(|| rayon::join(|| prefix_phases(2, 5, 16), || prefix_phases(2, 5, 16)));
            assert_eq!((x, y), (expected(5, 16), expected(5, 16)));
        }
    }

    #[test]
    fn a_panicking_block_ends_the_step_with_a_panic_not_a_hang() {
        let outcome = std::panic::catch_unwind(|| {
            pool(2).install(|| {
                run(
                    2,
                    (3, 8),
                    |_| {},
                    |p, b| {
                        if p == 1 && b == 5 {
                            panic!("block 5 of phase 1");
                        }
                    },
                )
            })
        });
        assert!(outcome.is_err());
    }
}

/// The phase protocol under loom (`RUSTFLAGS="--cfg loom" cargo test -p bearing-core --lib
/// loom_model`, as the test command runs it): every interleaving of a leader and one
/// helper, with every outcome the memory model allows for the orderings above. Blocks and the
/// leader read and write `loom` cells, so a read of the previous phase that is not ordered
/// after its writes is a data race loom reports.
#[cfg(all(test, loom))]
mod loom_model {
    use super::*;
    use loom::cell::UnsafeCell;
    use loom::sync::Arc;

    /// Cell `phase * (blocks + 1) + k`: block `k`'s output in that phase, `k = blocks` the
    /// leader's.
    struct Cells {
        values: Vec<UnsafeCell<usize>>,
        runs: Vec<AtomicUsize>,
        blocks: usize,
    }

    // SAFETY: the cells are only touched through loom's checked accessors.
    #[allow(unsafe_code)]
    unsafe impl Sync for Cells {}

    impl Cells {
        fn read(&self, phase: usize, k: usize) -> usize {
            // SAFETY: loom checks that no write races this read.
            #[allow(unsafe_code)]
            self.values[phase * (self.blocks + 1) + k].with(|v| unsafe { *v })
        }

        fn write(&self, phase: usize, k: usize, value: usize) {
            // SAFETY: loom checks that nothing races this write.
            #[allow(unsafe_code)]
            self.values[phase * (self.blocks + 1) + k].with_mut(|v| unsafe { *v = value })
        }

        /// What phase `phase` computes: one more than the sum of the previous phase's cells.
        fn input(&self, phase: usize) -> usize {
            if phase == 0 {
                return 0;
            }
            (0..=self.blocks).map(|k| self.read(phase - 1, k)).sum()
        }
    }

    #[test]
    fn each_phase_sees_all_of_the_previous_one_under_every_interleaving() {
        let (phases, blocks) = (3, 2);
        let mut model = loom::model::Builder::new();
        model.preemption_bound = Some(3);
        model.check(move || {
            let progress = Arc::new(Progress::new(2, phases, blocks));
            let cells = Arc::new(Cells {
                values: (0..phases * (blocks + 1))
                    .map(|_| UnsafeCell::new(0))
                    .collect(),
                runs: (0..phases).map(|_| AtomicUsize::new(0)).collect(),
                blocks,
            });
            let block = {
                let cells = cells.clone();
                Arc::new(move |phase: usize, b: usize| {
                    cells.runs[phase].fetch_add(1, Ordering::Relaxed);
                    cells.write(phase, b, cells.input(phase) + 1);
                })
            };
            let helper = {
                let (progress, block) = (progress.clone(), block.clone());
                loom::thread::spawn(move || progress.help(phases, 1, &*block))
            };
            // the leader writes its own cell of each phase; the blocks read it a phase later
            progress.lead(phases, |phase| cells.write(phase, blocks, 1), &*block);
            helper.join().expect("the helper finishes");
            // closed form: x_0 = 1, x_p = blocks x_{p-1} + 1 (the leader's) + 1
            let mut x = 1;
            for phase in 0..phases {
                assert_eq!(
                    cells.runs[phase].load(Ordering::Relaxed),
                    blocks,
                    "phase {phase}"
                );
                for b in 0..blocks {
                    assert_eq!(cells.read(phase, b), x, "phase {phase}, block {b}");
                }
                x = blocks * x + 2;
            }
        });
    }
}
