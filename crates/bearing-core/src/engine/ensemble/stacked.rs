//! Members of a small formation stepped together: `m` members of `n_f` followers are one
//! closed loop of `m` disjoint copies of the formation (`m n_f` followers, at most a block),
//! so that a step runs the block sweep the engine was built for over all of them at once,
//! instead of `m` steps of a few followers, each dominated by its fixed per-step costs.
//!
//! Nothing couples the copies: each follower's rates read its own member's neighbours, the
//! leader system (`eta`, `delta`) is the same for every member, and RK4 combines entry by
//! entry. So every entry of the stacked state is computed by the same operations, in the same
//! order, as in the run of its member alone, and each member's samples are recorded from its
//! own slice of the state by its own [`Sampler`]: bit for bit the run alone. A member whose
//! state or outputs stop being finite ends with the error its run alone ends with; its slice
//! is then zeroed, so that it neither spreads nor stops the others.

use super::{member_run, Keep, MemberRun};
use crate::engine::closed_loop::{ClosedLoop, Layout, BLOCK};
use crate::engine::prepared::Prepared;
use crate::engine::sampler::Sampler;
use crate::engine::simulate::SimOptions;
use crate::engine::watch::Reporter;
use crate::error::{CoreError, Result};
use crate::paper::control::Controller;
use crate::paper::formation::Formation;
use crate::paper::models::{ElModel, FollowerModels};
use crate::paper::scenario::{
    Initial, InitialObserver, InitialParameters, InitialVelocity, Scenario,
};
use std::sync::Arc;

/// Members per stack for a formation of `n_followers`: as many as fill a block (a stack of
/// one member is the run alone).
pub(super) fn members_per_stack(n_followers: usize) -> usize {
    (BLOCK / n_followers.max(1)).max(1)
}

/// Where member `k`'s entries sit in the stacked state, and in its own.
struct Slices {
    stacked: Layout,
    member: Layout,
    r: usize,
}

impl Slices {
    /// The member's parts of the stacked state: `(stacked start, member start, length)`,
    /// the shared leader system first.
    fn parts(&self, k: usize) -> [(usize, usize, usize); 5] {
        let (s, l) = (&self.stacked, &self.member);
        let (nf, d, w) = (l.nf, l.d, l.w);
        [
            (0, 0, l.q),
            (s.q + k * nf * d, l.q, nf * d),
            (s.qd + k * nf * d, l.qd, nf * d),
            (s.eta_hat + k * nf * w, l.eta_hat, nf * w),
            (s.theta_hat + k * self.r, l.theta_hat, self.r),
        ]
    }

    fn gather(&self, stacked: &[f64], k: usize, out: &mut [f64]) {
        for (from, to, len) in self.parts(k) {
            out[to..to + len].copy_from_slice(&stacked[from..from + len]);
        }
    }

    fn finite(&self, stacked: &[f64], k: usize) -> bool {
        self.parts(k)
            .iter()
            .all(|&(from, _, len)| stacked[from..from + len].iter().all(|x| x.is_finite()))
    }

    /// Zeroes member `k`'s own entries (not the shared leader system).
    fn clear(&self, stacked: &mut [f64], k: usize) {
        for (from, _, len) in &self.parts(k)[1..] {
            stacked[*from..*from + *len].fill(0.0);
        }
    }
}

/// The closed loop of the members side by side, from their initial states `y0`.
fn stacked_scenario(members: &[Scenario], y0: &[Vec<f64>], l: &Layout) -> Result<Scenario> {
    let sc = &members[0];
    let fm = &sc.formation;
    let (n, d, m) = (fm.n(), fm.dim(), members.len());
    let mut edges = Vec::with_capacity(m * fm.edges().len());
    let mut bearings = Vec::with_capacity(m * fm.bearings().len());
    let mut leaders = Vec::with_capacity(m * fm.n_leaders());
    for k in 0..m {
        edges.extend(fm.edges().iter().map(|&(i, j)| (k * n + i, k * n + j)));
        bearings.extend_from_slice(fm.bearings());
        leaders.extend(fm.leaders().iter().map(|&a| k * n + a));
    }
    // the stored bearings are unit to rounding, so they are taken as they are, bit for bit
    let formation = Formation::new(m * n, d, &edges, &bearings, &leaders)?;
    let models = FollowerModels::each(
        members
            .iter()
            .flat_map(|s| s.models.iter().cloned())
            .collect(),
    );
    let repeat = |gains: &[nalgebra::DMatrix<f64>]| {
        if gains.len() == 1 {
            gains.to_vec()
        } else {
            (0..m).flat_map(|_| gains.iter().cloned()).collect()
        }
    };
    let c = &sc.controller;
    let controller = Controller::new(c.observer_gain(), repeat(c.k_s()), repeat(c.k_theta()))?;
    let part = |y: &Vec<f64>, from: usize, to: usize| y[from..to].to_vec();
    let mut theta_hat = Vec::with_capacity(m * l.nf);
    for (s, y) in members.iter().zip(y0) {
        let mut off = l.theta_hat;
        for model in &s.models {
            theta_hat.push(y[off..off + model.n_params()].to_vec());
            off += model.n_params();
        }
    }
    let initial = Initial {
        leader_positions: members
            .iter()
            .flat_map(|s| s.initial.leader_positions.iter().copied())
            .collect(),
        follower_positions: y0.iter().flat_map(|y| part(y, l.q, l.qd)).collect(),
        velocity: InitialVelocity::Velocities(
            y0.iter().flat_map(|y| part(y, l.qd, l.eta_hat)).collect(),
        ),
        observer: InitialObserver::EtaHat(
            y0.iter()
                .flat_map(|y| part(y, l.eta_hat, l.theta_hat))
                .collect(),
        ),
        parameters: InitialParameters::ThetaHat(theta_hat),
    };
    Scenario::new(
        Arc::new(formation),
        sc.leader.clone(),
        models,
        controller,
        initial,
    )
}

/// Runs the members of one stack; `None` when they cannot be stacked (the caller then runs
/// them one by one, to the same numbers).
pub(super) fn run_stack(
    members: &[Scenario],
    prepared: &Prepared,
    opts: &SimOptions,
    keep: Keep,
    reporter: &Reporter,
    total: usize,
) -> Option<Vec<MemberRun>> {
    let tolerance = match keep {
        Keep::Samples => None,
        Keep::Metrics { tolerance } => Some(tolerance),
    };
    let m = members.len();
    let mut systems: Vec<ClosedLoop> = members
        .iter()
        .map(|s| ClosedLoop::new(s, prepared.p_flat()))
        .collect();
    let y0: Vec<Vec<f64>> = members
        .iter()
        .zip(&mut systems)
        .map(|(s, sys)| sys.initial_state(s))
        .collect::<Result<_>>()
        .ok()?;
    let member_layout = systems[0].layout();
    let stacked = stacked_scenario(members, &y0, &member_layout).ok()?;
    let mut sys = ClosedLoop::new(&stacked, prepared.p_flat());
    let mut y = sys.initial_state(&stacked).ok()?;
    let r = member_layout.len - member_layout.theta_hat;
    let slices = Slices {
        stacked: sys.layout(),
        member: member_layout,
        r,
    };
    // the stacked state holds every member's own initial state, to the bit
    let mut own = vec![0.0; member_layout.len];
    for (k, y0k) in y0.iter().enumerate() {
        slices.gather(&y, k, &mut own);
        if own.iter().zip(y0k).any(|(a, b)| a.to_bits() != b.to_bits()) {
            return None;
        }
    }
    let mut samplers = Vec::with_capacity(m);
    let mut done: Vec<Option<CoreError>> = Vec::with_capacity(m);
    for (k, s) in members.iter().enumerate() {
        match Sampler::new(s, prepared, opts, tolerance) {
            Ok(mut sampler) => {
                let first = sampler.first(&mut systems[k], &y0[k]);
                done.push(first.err());
                samplers.push(Some(sampler));
            }
            Err(e) => {
                done.push(Some(e));
                samplers.push(None);
            }
        }
    }
    let n_steps = opts.n_steps();
    let live = |done: &[Option<CoreError>]| done.iter().filter(|d| d.is_none()).count();
    for (k, d) in done.iter().enumerate() {
        if d.is_some() {
            slices.clear(&mut y, k);
            reporter.advance(n_steps, total);
        }
    }
    let report_every = (20_000 / (m * member_layout.nf).max(1)).max(1);
    let mut reported = 0;
    let mut next = vec![0.0; y.len()];
    for step in 1..=n_steps {
        if live(&done) == 0 {
            break;
        }
        let t = step as f64 * opts.dt;
        if !sys.step_into(&y, &mut next, opts.dt) {
            for k in 0..m {
                if done[k].is_none() && !slices.finite(&next, k) {
                    slices.gather(&next, k, &mut own);
                    let sampler = samplers[k].as_mut().expect("a live member has a sampler");
                    done[k] = Some(sampler.diverged(&mut systems[k], &own, t));
                    slices.clear(&mut next, k);
                    // its steps since the last report and those it will not take
                    reporter.advance(n_steps - reported, total);
                }
            }
        }
        std::mem::swap(&mut y, &mut next);
        if step % opts.sample_every == 0 || step == n_steps {
            for k in 0..m {
                if done[k].is_some() {
                    continue;
                }
                slices.gather(&y, k, &mut own);
                let sampler = samplers[k].as_mut().expect("a live member has a sampler");
                if let Err(e) = sampler.sample(&mut systems[k], &own, t) {
                    done[k] = Some(e);
                    slices.clear(&mut y, k);
                    reporter.advance(n_steps - reported, total);
                }
            }
        }
        if step % report_every == 0 {
            let go = reporter.advance((step - reported) * live(&done), total);
            reported = step;
            if !go {
                let stopped = || CoreError::Interrupted {
                    time: t,
                    partial: Box::default(),
                };
                return Some((0..m).map(|_| member_run(Err(stopped()), None)).collect());
            }
        }
    }
    reporter.advance((n_steps - reported) * live(&done), total);
    Some(
        samplers
            .into_iter()
            .zip(done)
            .map(|(sampler, d)| {
                let metrics = sampler.as_ref().and_then(|s| s.metrics());
                match (sampler, d) {
                    (_, Some(e)) => member_run(Err(e), metrics),
                    (Some(mut s), None) => member_run(Ok(s.take()), metrics),
                    (None, None) => unreachable!("a member without a sampler has its error"),
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::ensemble::{member_scenario, Member};
    use crate::engine::simulate::simulate;
    use crate::paper::models::{Model, SeedPlanar, SEED_THETA};
    use crate::problems::{lattice_3d, seed_example};
    use bearing_linalg::Rng;

    fn members(sc: &Scenario, count: usize, seed: u64) -> Vec<Scenario> {
        let mut rng = Rng::new(seed);
        (0..count)
            .map(|_| {
                let mut initial = sc.initial.clone();
                for x in &mut initial.follower_positions {
                    *x += 0.5 * (2.0 * rng.uniform() - 1.0);
                }
                member_scenario(
                    sc,
                    &Member {
                        initial,
                        models: None,
                    },
                )
                .expect("member")
            })
            .collect()
    }

    fn stack(ms: &[Scenario], opts: &SimOptions, keep: Keep) -> Vec<MemberRun> {
        let prepared = Prepared::new(&ms[0]).expect("set-up");
        let total = opts.n_steps() * ms.len();
        run_stack(ms, &prepared, opts, keep, &Reporter::default(), total)
            .expect("the members stack")
    }

    #[test]
    fn stacked_members_equal_their_runs_alone_bit_for_bit() {
        for sc in [
            seed_example().expect("seed"),
            lattice_3d(3, 3, 2, 1).expect("3-D"),
        ] {
            let ms = members(&sc, 9, 4);
            let opts = SimOptions::new(0.3, 1e-3, 7);
            let runs = stack(&ms, &opts, Keep::Samples);
            for (k, (run, m)) in runs.iter().zip(&ms).enumerate() {
                assert!(run.error.is_none(), "member {k}: {:?}", run.error);
                let alone = simulate(m, &opts, &mut |_| true).expect("alone");
                assert_eq!(run.samples, alone, "member {k}");
            }
        }
    }

    #[test]
    fn a_diverging_stacked_member_ends_as_alone_and_the_others_run_on() {
        let sc = seed_example().expect("seed");
        let mut ms = members(&sc, 4, 8);
        let theta: Vec<f64> = SEED_THETA.iter().map(|t| t * 1e-6).collect();
        let light = Model::SeedPlanar(SeedPlanar::new(&theta).expect("light"));
        let nf = sc.formation.n_followers();
        ms[2] = Scenario::new(
            ms[2].formation.clone(),
            ms[2].leader.clone(),
            FollowerModels::shared(light, nf),
            ms[2].controller.clone(),
            ms[2].initial.clone(),
        )
        .expect("light member");
        let opts = SimOptions::new(0.2, 1e-3, 1);
        let runs = stack(&ms, &opts, Keep::Metrics { tolerance: 0.5 });
        for (k, (run, m)) in runs.iter().zip(&ms).enumerate() {
            let mut metrics = crate::engine::run_metrics::RunMetrics::new(0.5);
            let prepared = Prepared::new(m).expect("set-up");
            let alone = crate::engine::simulate::simulate_metrics(
                m,
                &prepared,
                &opts,
                &mut metrics,
                &mut |_| true,
            );
            assert_eq!(run.metrics, Some(metrics), "member {k}");
            match (&run.error, alone) {
                (None, Ok(_)) => assert_ne!(k, 2),
                (
                    Some(CoreError::Diverged {
                        time, suggested_dt, ..
                    }),
                    Err(CoreError::Diverged {
                        time: t,
                        suggested_dt: s,
                        ..
                    }),
                ) => {
                    assert_eq!(k, 2);
                    assert_eq!((*time, *suggested_dt), (t, s));
                }
                (mine, theirs) => panic!("member {k}: {mine:?} against {theirs:?}"),
            }
        }
    }
}
