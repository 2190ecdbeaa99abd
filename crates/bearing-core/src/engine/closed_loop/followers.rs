//! The followers' models as the hot loop reads them (by concrete type when every follower
//! has the same kind) and the dispatch that compiles a visitor for the scenario's dimensions
//! and model type.

use super::law::{Dim, Fixed, Runtime};
use crate::paper::models::FollowerModels;
use crate::paper::models::{for_each_model, ElModel, Model};

/// The followers' models, by concrete type when every follower has the same kind, so that
/// the hot loop is compiled for that model (its regressor inlined) rather than dispatching;
/// and stored once when every follower has the same model (the usual large formation: one copy
/// instead of one per follower, in memory and in what each follower reads per stage), with
/// stride 0 like a shared `Lambda_s`.
#[derive(Debug, Clone)]
pub(super) struct Followers {
    pub(super) kind: Kinds,
    /// Follower `i`'s model is the list's entry `i * stride`: 0 when one model is shared.
    pub(super) stride: usize,
    /// Number of followers.
    pub(super) n: usize,
}

/// The models of every follower as the hot loop reads them: `get(i)` is follower `i`'s.
pub(super) struct Models<'a, M> {
    pub(super) list: &'a [M],
    pub(super) stride: usize,
    pub(super) n: usize,
}

// (derived, these would ask `M: Copy`)
impl<M> Clone for Models<'_, M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Models<'_, M> {}

impl<'a, M> Models<'a, M> {
    /// Follower `i`'s model.
    #[inline(always)]
    pub(super) fn get(&self, i: usize) -> &'a M {
        &self.list[i * self.stride]
    }

    /// Number of followers.
    pub(super) fn len(&self) -> usize {
        self.n
    }

    /// Every follower's model (the list), or `None` when one model is shared.
    #[inline(always)]
    pub(super) fn each(&self) -> Option<&'a [M]> {
        (self.stride != 0).then_some(self.list)
    }
}

impl Followers {
    pub(super) fn new(models: &FollowerModels) -> Self {
        // the scenario stores a shared model once: the engine reads it with stride 0
        let stored = models.stored();
        let kind = Kinds::new(stored);
        let stride = usize::from(stored.len() != 1);
        Followers {
            kind,
            stride,
            n: models.len(),
        }
    }

    /// Whether one model is stored for every follower.
    #[cfg(test)]
    pub(super) fn is_shared(&self) -> bool {
        self.stride == 0
    }

    /// `list` (this one's list, by type) as the hot loop reads it.
    pub(super) fn view<'a, M>(&self, list: &'a [M]) -> Models<'a, M> {
        Models {
            list,
            stride: self.stride,
            n: self.n,
        }
    }
}

/// Work over every follower, compiled for one dimension pair and one model type.
pub(super) trait Visitor {
    type Out;
    fn run<D: Dim, W: Dim, M: ElModel + Sync>(
        self,
        dim: D,
        wdim: W,
        models: Models<'_, M>,
    ) -> Self::Out;
}

/// Generates [`Kinds`] and the two dispatches from the model registry: one list variant and
/// one match arm per model type, compiled for the dimensions the registry gives it.
macro_rules! declare_kinds {
    ($($file:ident :: $ty:ident in $dims:tt),+ $(,)?) => {
        /// The followers' model list, by type (`Mixed` when the kinds differ).
        #[derive(Debug, Clone)]
        pub(super) enum Kinds {
            $($ty(Vec<crate::paper::models::$ty>),)+
            Mixed(Vec<Model>),
        }

        impl Kinds {
            pub(super) fn new(models: &[Model]) -> Self {
                $(
                    // every model of this variant, or none
                    if let Some(v) = models
                        .iter()
                        .map(|m| match m {
                            Model::$ty(m) => Some(m.clone()),
                            #[allow(unreachable_patterns)]
                            _ => None,
                        })
                        .collect::<Option<Vec<_>>>()
                        .filter(|v| !v.is_empty())
                    {
                        return Kinds::$ty(v);
                    }
                )+
                Kinds::Mixed(models.to_vec())
            }
        }

        /// Calls `v` with `d` and `w` as compile-time constants where they are common (`d`
        /// in 2, 3; `w` in 2, 3, 4) and with the concrete model type when the followers share
        /// one. A model registered for one dimension is compiled for that one only (the
        /// scenario refuses it in any other).
        pub(super) fn dispatch<V: Visitor>(models: &Followers, d: usize, w: usize, v: V) -> V::Out {
            macro_rules! by_w {
                ($dim:expr, $m:expr) => {
                    match w {
                        2 => v.run($dim, Fixed::<2>, $m),
                        3 => v.run($dim, Fixed::<3>, $m),
                        4 => v.run($dim, Fixed::<4>, $m),
                        _ => v.run($dim, Runtime(w), $m),
                    }
                };
            }
            macro_rules! by_d {
                (2, $m:expr) => {
                    by_w!(Fixed::<2>, $m)
                };
                (3, $m:expr) => {
                    by_w!(Fixed::<3>, $m)
                };
                (any, $m:expr) => {
                    match d {
                        2 => by_w!(Fixed::<2>, $m),
                        3 => by_w!(Fixed::<3>, $m),
                        _ => by_w!(Runtime(d), $m),
                    }
                };
            }
            match &models.kind {
                $(Kinds::$ty(m) => by_d!($dims, models.view(m)),)+
                Kinds::Mixed(m) => by_d!(any, models.view(m)),
            }
        }

        /// Calls `v` with `d` and `w` read at run time and the concrete model type: one
        /// compiled copy per model type for the paths off the hot loop (the arithmetic, and
        /// so every bit of the result, is the same as the fixed dimensions').
        pub(super) fn dispatch_runtime<V: Visitor>(
            models: &Followers,
            d: usize,
            w: usize,
            v: V,
        ) -> V::Out {
            let (d, w) = (Runtime(d), Runtime(w));
            match &models.kind {
                $(Kinds::$ty(list) => v.run(d, w, models.view(list)),)+
                Kinds::Mixed(list) => v.run(d, w, models.view(list)),
            }
        }
    };
}

for_each_model!(declare_kinds);
