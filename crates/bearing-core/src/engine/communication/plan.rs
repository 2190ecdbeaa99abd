//! The communication options of a run checked against its scenario and step, in steps and
//! neighbour entries: everything the run reads, and every refusal made before it starts.

use super::{draw, purpose, Communication, Delay, Noise, Offsets};
use crate::engine::closed_loop::ClosedLoop;
use crate::error::{CoreError, Result};
use crate::paper::scenario::Scenario;

/// A quantity in seconds as a whole number of steps of `dt`, within `1e-9` of a step.
pub(super) fn whole_steps(field: &str, seconds: f64, dt: f64) -> Result<usize> {
    let steps = seconds / dt;
    let k = steps.round();
    if !seconds.is_finite() || seconds < 0.0 || (steps - k).abs() > 1e-9 * k.max(1.0) {
        return Err(CoreError::invalid(
            field,
            format!(
                "{seconds} s is not a whole number of steps of dt = {dt} ({steps} steps); \
                 sampling instants, offsets, delays with sampling and switching times fall \
                 on step ends"
            ),
        ));
    }
    Ok(k as usize)
}

/// A switch by step: the formation's edges going down, and coming back.
pub(super) type StepSwitch = (usize, Vec<usize>, Vec<usize>);

/// The checked communication of one run.
#[derive(Debug, Clone)]
pub(super) struct Plan {
    /// Sampling period in steps, or continuous.
    pub period: Option<usize>,
    /// Per follower slot, its offset in steps.
    pub offsets: Vec<usize>,
    /// Per neighbour entry, its delay in steps (whole with sampling).
    pub delay: Vec<f64>,
    /// The distinct delays with their entries, zero first when there is one.
    pub groups: Vec<(f64, Vec<usize>)>,
    /// Per neighbour entry, the receiving and the sending agent (the draws' keys).
    pub agents: Vec<(usize, usize)>,
    /// Switches by step: the formation's edges going down, coming back.
    pub switches: Vec<StepSwitch>,
    pub loss: f64,
    pub position_noise: f64,
    pub velocity_noise: f64,
    pub noise: Noise,
    pub seed: u64,
}

impl Plan {
    /// Checks `comm` for a run of `sc` (compiled as `sys`) with steps of `dt`.
    pub(super) fn new(
        comm: &Communication,
        sc: &Scenario,
        sys: &ClosedLoop,
        dt: f64,
    ) -> Result<Self> {
        let fm = &sc.formation;
        let (nf, n) = (fm.n_followers(), fm.n());
        let agent_of = |slot: usize| {
            if slot < nf {
                fm.followers()[slot]
            } else {
                fm.leaders()[slot - nf]
            }
        };
        let agents: Vec<(usize, usize)> = sys
            .entries()
            .iter()
            .map(|e| (agent_of(e.follower), agent_of(e.slot)))
            .collect();
        let level = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(CoreError::invalid(
                    field,
                    format!("{v}; expected a finite value >= 0"),
                ))
            }
        };
        let loss = comm.loss;
        if !(0.0..=1.0).contains(&loss) {
            return Err(CoreError::invalid(
                "communication.loss",
                format!("{loss}; expected a probability in [0, 1]"),
            ));
        }
        let position_noise = level("communication.position_noise", comm.position_noise)?;
        let velocity_noise = level("communication.velocity_noise", comm.velocity_noise)?;
        let period = match comm.period {
            None => None,
            Some(t) => {
                let p = whole_steps("communication.period", t, dt)?;
                if p == 0 {
                    return Err(CoreError::invalid(
                        "communication.period",
                        format!("{t}; expected at least one step (dt = {dt})"),
                    ));
                }
                Some(p)
            }
        };
        if period.is_none() {
            for (field, v) in [
                ("communication.loss", loss),
                ("communication.position_noise", position_noise),
                ("communication.velocity_noise", velocity_noise),
            ] {
                if v != 0.0 {
                    return Err(CoreError::invalid(
                        field,
                        "loss and noise act on samples: give communication.period",
                    ));
                }
            }
            if comm.offsets != Offsets::Zero {
                return Err(CoreError::invalid(
                    "communication.offsets",
                    "offsets are of sampling instants: give communication.period",
                ));
            }
        }
        let offsets = match (&comm.offsets, period) {
            (Offsets::Zero, _) | (_, None) => vec![0; nf],
            (Offsets::Random, Some(p)) => fm
                .followers()
                .iter()
                .map(|&i| {
                    ((draw(comm.seed, purpose::OFFSET, i, 0, 0, 0) * p as f64) as usize).min(p - 1)
                })
                .collect(),
            (Offsets::Given(v), Some(p)) => {
                if v.len() != n {
                    return Err(CoreError::invalid(
                        "communication.offsets",
                        format!("{} values; expected one per agent ({n})", v.len()),
                    ));
                }
                let mut out = Vec::with_capacity(nf);
                for &i in fm.followers() {
                    let o = whole_steps(&format!("communication.offsets[{i}]"), v[i], dt)?;
                    if o >= p {
                        return Err(CoreError::invalid(
                            format!("communication.offsets[{i}]"),
                            format!("{} s; expected less than the period", v[i]),
                        ));
                    }
                    out.push(o);
                }
                out
            }
        };
        let delay = delays(comm, &agents, dt, period.is_some())?;
        let mut distinct: Vec<f64> = delay.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        let groups = distinct
            .into_iter()
            .map(|tau| {
                let which = (0..delay.len()).filter(|&e| delay[e] == tau).collect();
                (tau, which)
            })
            .collect();
        let switches = switches(comm, sc, dt)?;
        Ok(Plan {
            period,
            offsets,
            delay,
            groups,
            agents,
            switches,
            loss,
            position_noise,
            velocity_noise,
            noise: comm.noise,
            seed: comm.seed,
        })
    }

    /// Whether the formation's `edge` is up at step `step` (after that step's switches).
    pub(super) fn up_at(&self, edge: usize, step: usize) -> bool {
        let mut up = true;
        for (_, down, back) in self.switches.iter().take_while(|s| s.0 <= step) {
            if down.contains(&edge) {
                up = false;
            } else if back.contains(&edge) {
                up = true;
            }
        }
        up
    }

    /// The largest delay, in steps.
    pub(super) fn max_delay(&self) -> f64 {
        self.delay.iter().copied().fold(0.0, f64::max)
    }
}

/// Per neighbour entry, its delay in steps: whole with sampling, else 0 or at least one step.
fn delays(
    comm: &Communication,
    agents: &[(usize, usize)],
    dt: f64,
    sampled: bool,
) -> Result<Vec<f64>> {
    let mut out = vec![0.0; agents.len()];
    let mut set = |field: &str, e: usize, tau: f64| -> Result<()> {
        if !tau.is_finite() || tau < 0.0 {
            return Err(CoreError::invalid(
                field,
                format!("{tau}; expected a delay >= 0 s"),
            ));
        }
        out[e] = if sampled {
            whole_steps(field, tau, dt)? as f64
        } else {
            let steps = tau / dt;
            if steps > 0.0 && steps < 1.0 - 1e-9 {
                return Err(CoreError::invalid(
                    field,
                    format!(
                        "{tau} s is shorter than one step (dt = {dt}): a continuous delay must \
                         be 0 or at least dt, so that every RK4 stage reads a finished step; \
                         lower dt"
                    ),
                ));
            }
            if (steps - 1.0).abs() <= 1e-9 {
                1.0
            } else {
                steps
            }
        };
        Ok(())
    };
    match &comm.delay {
        Delay::Uniform(tau) => {
            for e in 0..agents.len() {
                set("communication.delay", e, *tau)?;
            }
        }
        Delay::PerLink(links) => {
            for (q, &(i, j, tau)) in links.iter().enumerate() {
                let field = format!("communication.delay[{q}]");
                let e = agents.iter().position(|&a| a == (i, j)).ok_or_else(|| {
                    CoreError::invalid(
                        &field,
                        format!(
                            "({i}, {j}) is not a link into a follower: follower {i} does not \
                             read agent {j}"
                        ),
                    )
                })?;
                set(&field, e, tau)?;
            }
        }
    }
    Ok(out)
}

/// The schedule by step, with every link an edge of the formation.
fn switches(comm: &Communication, sc: &Scenario, dt: f64) -> Result<Vec<StepSwitch>> {
    let fm = &sc.formation;
    let edge_of = |field: &str, (a, b): (usize, usize)| {
        fm.edges()
            .iter()
            .position(|&(u, v)| (u, v) == (a, b) || (u, v) == (b, a))
            .ok_or_else(|| {
                CoreError::invalid(
                    field,
                    format!(
                        "({a}, {b}) is not an edge of the formation: only its links can go \
                         down and come back (a new link has no desired bearing)"
                    ),
                )
            })
    };
    let mut out: Vec<StepSwitch> = Vec::with_capacity(comm.schedule.len());
    for (s, switch) in comm.schedule.iter().enumerate() {
        let field = format!("communication.schedule[{s}]");
        let step = whole_steps(&format!("{field}.time"), switch.time, dt)?;
        let edges = |name: &str, list: &[(usize, usize)]| {
            list.iter()
                .enumerate()
                .map(|(q, &l)| edge_of(&format!("{field}.{name}[{q}]"), l))
                .collect::<Result<Vec<usize>>>()
        };
        let (down, up) = (edges("remove", &switch.remove)?, edges("add", &switch.add)?);
        if let Some(k) = down.iter().find(|k| up.contains(k)) {
            return Err(CoreError::invalid(
                field,
                format!("edge {:?} both goes down and comes back", fm.edges()[*k]),
            ));
        }
        out.push((step, down, up));
    }
    // at equal steps, switches apply in the order given
    out.sort_by_key(|s| s.0);
    Ok(out)
}
