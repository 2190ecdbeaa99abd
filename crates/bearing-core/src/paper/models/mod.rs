//! Euler-Lagrange follower models `M(q) qdd + C(q, qd) qd + D(q, qd) qd + g(q) = tau` with
//! their linear parameterisation `Y(q, qd, zeta, zeta_dot) theta = M zeta_dot + C zeta +
//! D qd + g` (the paper's Property 2.2; `g = 0` in the paper's models), and the
//! registry from which the `Model` enum and the engine's per-type dispatch are generated.

mod follower_models;
pub mod properties;

pub use follower_models::{FollowerModels, Iter as FollowerModelsIter};

use crate::error::{CoreError, Result};
use crate::limits::MAX_REGRESSOR;

/// The registry: every model type, after the file that holds it, with the configuration
/// dimensions the hot loop is compiled for (`2`, `3` or `any`). The `Model` enum, its kind
/// names and constructor, and the engine's lists and dispatch by type are all generated from
/// this list (`$then` receives it), so a new model is its file and one line here.
macro_rules! for_each_model {
    ($then:ident) => {
        $then! {
            seed_planar::SeedPlanar in 2,
            consistent_planar::ConsistentPlanar in 2,
            point_mass::PointMass in any,
            marine_vehicle::MarineVehicle in 3,
        }
    };
}
pub(crate) use for_each_model;

// The planar models' default parameters (the seed example's), which the bindings hand to
// Python as the one definition.
pub use consistent_planar::CONSISTENT_THETA;
pub use seed_planar::SEED_THETA;

/// The arguments of the regressor `Y(q, qd, zeta, zeta_dot)`, one `Copy` value: the four
/// state slices and the model's [`ElModel::configuration_terms`] of `q`, computed once per
/// evaluation and shared with the dynamics. Passed by value into `#[inline(always)]` code it
/// costs nothing over separate arguments: after inlining the fields are the same registers.
#[derive(Debug, Clone, Copy)]
pub struct RegressorArgs<'a> {
    /// [`ElModel::configuration_terms`] of `q` (of the model the arguments are for).
    pub terms: [f64; 2],
    /// Configuration `q` (`d`).
    pub q: &'a [f64],
    /// Velocity `qd` (`d`).
    pub qdot: &'a [f64],
    /// The auxiliary signal `zeta` (`d`).
    pub zeta: &'a [f64],
    /// Its derivative `zeta_dot` (`d`).
    pub zeta_dot: &'a [f64],
}

impl<'a> RegressorArgs<'a> {
    /// The arguments at a state, with `model`'s configuration terms of `q`.
    #[inline(always)]
    pub fn new<M: ElModel + ?Sized>(
        model: &M,
        q: &'a [f64],
        qdot: &'a [f64],
        zeta: &'a [f64],
        zeta_dot: &'a [f64],
    ) -> Self {
        RegressorArgs {
            terms: model.configuration_terms(q),
            q,
            qdot,
            zeta,
            zeta_dot,
        }
    }
}

/// What every Euler-Lagrange model provides. Matrices are written row-major into `out`.
pub trait ElModel {
    /// Configuration dimension `d`.
    fn dim(&self) -> usize;
    /// The true parameter vector `theta` (length `r`).
    fn theta(&self) -> &[f64];
    /// `Some(r)` when every model of this type has `r` parameters: lets the hot loop index
    /// parameters with a compile-time stride.
    const PARAMS: Option<usize> = None;
    /// Number of parameters `r`.
    fn n_params(&self) -> usize {
        self.theta().len()
    }
    /// Inertia matrix `M(q)` (`d x d`).
    fn inertia(&self, q: &[f64], out: &mut [f64]);
    /// Time derivative `dM/dt = sum_k (dM/dq_k) qd_k` (`d x d`).
    fn inertia_rate(&self, q: &[f64], qdot: &[f64], out: &mut [f64]);
    /// Coriolis and centripetal matrix `C(q, qd)` (`d x d`).
    fn coriolis(&self, q: &[f64], qdot: &[f64], out: &mut [f64]);
    /// Damping matrix `D(q, qd)` (`d x d`): the paper's `D_i(q_i)`, here also allowed to
    /// depend on the velocity (quadratic drag), which Property 2.2 still covers as long as
    /// `D(q, qd) qd` is linear in the parameters.
    fn damping(&self, q: &[f64], qdot: &[f64], out: &mut [f64]);
    /// Restoring force `g(q)` (`d`): gravity, buoyancy. Zero in the paper's model, and
    /// otherwise carried by the regressor like the damping.
    fn restoring(&self, _q: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    /// Terms of the configuration that the regressor and the dynamics share, computed once
    /// per evaluation (`sin q_2`, `cos q_2` for the planar models; unused otherwise).
    #[inline(always)]
    fn configuration_terms(&self, _q: &[f64]) -> [f64; 2] {
        [0.0; 2]
    }
    /// Regressor `Y(q, qd, zeta, zeta_dot)` (`d x r`) at `x`.
    fn regressor(&self, x: RegressorArgs<'_>, out: &mut [f64]);
    /// [`ElModel::acceleration`] given [`ElModel::configuration_terms`] of `q`.
    fn acceleration_with(
        &self,
        terms: [f64; 2],
        q: &[f64],
        qdot: &[f64],
        tau: &[f64],
        out: &mut [f64],
    );
    /// `Y theta_hat` (`d` values) into `y_theta` and `Y^T s` (`r` values) into `yt_s` for
    /// the regressor `Y` at `x`: the two products the adaptive law needs. Models override it
    /// to form `Y` in a buffer of their own size, so that after inlining its structural
    /// zeros cost nothing.
    #[inline(always)]
    fn regressor_products(
        &self,
        x: RegressorArgs<'_>,
        theta_hat: &[f64],
        s: &[f64],
        y_theta: &mut [f64],
        yt_s: &mut [f64],
    ) {
        let mut y = [0.0; MAX_REGRESSOR];
        let y = &mut y[..x.zeta.len() * theta_hat.len()];
        self.regressor(x, y);
        regressor_times(y, theta_hat, s, y_theta, yt_s);
    }
    /// Acceleration of the true model, `qdd = M^{-1} (tau - C qd - D qd - g)`.
    #[inline(always)]
    fn acceleration(&self, q: &[f64], qdot: &[f64], tau: &[f64], out: &mut [f64]) {
        self.acceleration_with(self.configuration_terms(q), q, qdot, tau, out)
    }
    /// `inf_q lambda_min(M(q))`, the `m_i` of the paper's Remark 3 (exact for these models).
    fn inertia_lower_bound(&self) -> f64;
}

/// What the registry needs of a model type beyond [`ElModel`]: its name in scenario files
/// and its constructor from that name's data.
pub trait ModelKind: ElModel + Sized {
    /// The kind name (`point_mass`), as scenario files and the Python classes spell it.
    const KIND: &'static str;
    /// Builds the model from its dimension (the formation's) and parameters, validating
    /// them; errors name the field (`theta[3]`, `dim`).
    fn from_theta(dim: usize, theta: &[f64]) -> Result<Self>;
}

/// `match` over the variants `$ty` of [`Model`], binding the model to `$m` in `$e`.
macro_rules! dispatch {
    ($self:ident, [$($ty:ident),+], $m:ident => $e:expr) => {
        match $self {
            $(Model::$ty($m) => $e,)+
        }
    };
}

/// Declares the model files and generates [`Model`] and its impls from the registry.
macro_rules! declare_models {
    ($($file:ident :: $ty:ident in $dims:tt),+ $(,)?) => {
        $(
            mod $file;
            pub use $file::$ty;
        )+

        /// Every registered model type, for a re-export by name.
        pub mod kinds {
            $(pub use super::$ty;)+
        }

        /// The kind names of the registered models, in registry order.
        pub const KINDS: &[&str] = &[$(<$ty as ModelKind>::KIND),+];

        /// One follower's model. An enum rather than a trait object so that the hot loop
        /// dispatches with a predictable branch and models can be cloned and compared.
        #[derive(Debug, Clone, PartialEq)]
        pub enum Model {
            $(
                #[doc = concat!("A [`", stringify!($ty), "`].")]
                $ty($ty),
            )+
        }

        impl Model {
            /// The model's kind name ([`ModelKind::KIND`] of its type).
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Model::$ty(_) => <$ty as ModelKind>::KIND,)+
                }
            }

            /// Builds a model from its kind name, dimension and parameters.
            pub fn from_kind(kind: &str, dim: usize, theta: &[f64]) -> Result<Self> {
                $(
                    if kind == <$ty as ModelKind>::KIND {
                        return <$ty as ModelKind>::from_theta(dim, theta).map(Model::$ty);
                    }
                )+
                Err(CoreError::invalid(
                    "kind",
                    format!("unknown model kind {kind:?}; expected one of {}", KINDS.join(", ")),
                ))
            }
        }

        impl ElModel for Model {
            fn dim(&self) -> usize {
                dispatch!(self, [$($ty),+], m => m.dim())
            }
            fn theta(&self) -> &[f64] {
                dispatch!(self, [$($ty),+], m => m.theta())
            }
            fn inertia(&self, q: &[f64], out: &mut [f64]) {
                dispatch!(self, [$($ty),+], m => m.inertia(q, out))
            }
            fn inertia_rate(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
                dispatch!(self, [$($ty),+], m => m.inertia_rate(q, qdot, out))
            }
            fn coriolis(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
                dispatch!(self, [$($ty),+], m => m.coriolis(q, qdot, out))
            }
            fn damping(&self, q: &[f64], qdot: &[f64], out: &mut [f64]) {
                dispatch!(self, [$($ty),+], m => m.damping(q, qdot, out))
            }
            fn restoring(&self, q: &[f64], out: &mut [f64]) {
                dispatch!(self, [$($ty),+], m => m.restoring(q, out))
            }
            #[inline(always)]
            fn configuration_terms(&self, q: &[f64]) -> [f64; 2] {
                dispatch!(self, [$($ty),+], m => m.configuration_terms(q))
            }
            #[inline(always)]
            fn regressor(&self, x: RegressorArgs<'_>, out: &mut [f64]) {
                dispatch!(self, [$($ty),+], m => m.regressor(x, out))
            }
            #[inline(always)]
            fn regressor_products(
                &self,
                x: RegressorArgs<'_>,
                theta_hat: &[f64],
                s: &[f64],
                y_theta: &mut [f64],
                yt_s: &mut [f64],
            ) {
                dispatch!(self, [$($ty),+], m => m.regressor_products(
                    x, theta_hat, s, y_theta, yt_s
                ))
            }
            #[inline(always)]
            fn acceleration_with(
                &self,
                terms: [f64; 2],
                q: &[f64],
                qdot: &[f64],
                tau: &[f64],
                out: &mut [f64],
            ) {
                dispatch!(self, [$($ty),+], m => m.acceleration_with(terms, q, qdot, tau, out))
            }
            fn inertia_lower_bound(&self) -> f64 {
                dispatch!(self, [$($ty),+], m => m.inertia_lower_bound())
            }
        }
    };
}

for_each_model!(declare_models);

/// `Y theta` into `y_theta` and `Y^T s` into `yt_s` for a row-major `d x r` regressor `y`.
#[inline(always)]
pub(crate) fn regressor_times(
    y: &[f64],
    theta: &[f64],
    s: &[f64],
    y_theta: &mut [f64],
    yt_s: &mut [f64],
) {
    let r = theta.len();
    yt_s.fill(0.0);
    for ((row, yt), sp) in y.chunks_exact(r).zip(y_theta.iter_mut()).zip(s) {
        *yt = row.iter().zip(theta).map(|(a, b)| a * b).sum();
        for (acc, v) in yt_s.iter_mut().zip(row) {
            *acc += v * sp;
        }
    }
}

/// Checks that `theta` has `expected` finite entries.
pub(crate) fn check_theta(theta: &[f64], expected: usize, model: &str) -> Result<()> {
    if theta.len() != expected {
        return Err(CoreError::invalid(
            "theta",
            format!("{} values; {model} has {expected} parameters", theta.len()),
        ));
    }
    if let Some(k) = theta.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::invalid(
            format!("theta[{k}]"),
            "parameter is not finite",
        ));
    }
    Ok(())
}

/// The planar inertia `M = diag(a + b cos q_2, m_2)` shared by both planar models, with the
/// checks of Property 2.1 over all configurations.
pub(crate) fn check_planar_inertia(a: f64, b: f64, m2: f64, idx: [usize; 3]) -> Result<()> {
    if a - b.abs() <= 0.0 {
        return Err(CoreError::invalid(
            format!("theta[{}]", idx[0]),
            format!(
                "a = {a} and b = {b} give M_11 = a + b cos(q_2) <= 0 at some configuration \
                 (Property 2.1 needs a > |b|)"
            ),
        ));
    }
    if m2 <= 0.0 {
        return Err(CoreError::invalid(
            format!("theta[{}]", idx[2]),
            format!("m2 = {m2}; the inertia M_22 must be positive (Property 2.1)"),
        ));
    }
    Ok(())
}

/// Damping must be non-negative: a negative one would be an energy source, not a model.
pub(crate) fn check_damping(value: f64, idx: usize) -> Result<()> {
    if value < 0.0 {
        return Err(CoreError::invalid(
            format!("theta[{idx}]"),
            format!("damping {value} is negative; expected >= 0"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
