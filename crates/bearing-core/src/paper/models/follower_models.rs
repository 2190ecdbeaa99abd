//! Which model each follower has: one shared by all (stored once, as a large formation of
//! one vehicle type needs), or one each.

use super::Model;

/// The followers' models, follower `i`'s at `[i]` (followers ascending). A model shared by
/// every follower is stored once; `each` also stores once when every given model is equal.
#[derive(Debug, Clone, PartialEq)]
pub struct FollowerModels {
    /// One model (shared) or one per follower.
    list: Vec<Model>,
    /// Number of followers.
    n: usize,
}

impl FollowerModels {
    /// `model` for each of `n` followers, stored once.
    pub fn shared(model: Model, n: usize) -> Self {
        FollowerModels {
            list: vec![model],
            n,
        }
    }

    /// Follower `i` has `models[i]`; stored once when they are all equal.
    pub fn each(models: Vec<Model>) -> Self {
        let n = models.len();
        match models.first() {
            Some(first) if models.iter().all(|m| m == first) => {
                let first = models.into_iter().next().expect("a first model");
                FollowerModels::shared(first, n)
            }
            _ => FollowerModels { list: models, n },
        }
    }

    /// Number of followers.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no followers.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Whether one model is stored for every follower.
    pub fn is_shared(&self) -> bool {
        self.list.len() == 1 && self.n != 1
    }

    /// The models as stored: one when shared, one per follower otherwise.
    pub fn stored(&self) -> &[Model] {
        &self.list
    }

    /// Every follower's model, in follower order (a shared one `len()` times).
    pub fn iter(&self) -> Iter<'_> {
        self.into_iter()
    }
}

impl std::ops::Index<usize> for FollowerModels {
    type Output = Model;

    /// Follower `i`'s model.
    fn index(&self, i: usize) -> &Model {
        assert!(i < self.n, "follower {i} of {}", self.n);
        &self.list[if self.list.len() == 1 { 0 } else { i }]
    }
}

impl From<Vec<Model>> for FollowerModels {
    fn from(models: Vec<Model>) -> Self {
        FollowerModels::each(models)
    }
}

impl<'a> IntoIterator for &'a FollowerModels {
    type Item = &'a Model;
    type IntoIter = Iter<'a>;

    /// Every follower's model, in follower order.
    fn into_iter(self) -> Iter<'a> {
        Iter {
            models: self,
            next: 0,
        }
    }
}

/// Every follower's model, in follower order ([`FollowerModels::iter`]).
#[derive(Debug, Clone)]
pub struct Iter<'a> {
    models: &'a FollowerModels,
    next: usize,
}

impl<'a> Iterator for Iter<'a> {
    type Item = &'a Model;

    fn next(&mut self) -> Option<&'a Model> {
        (self.next < self.models.n).then(|| {
            self.next += 1;
            &self.models[self.next - 1]
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.models.n - self.next;
        (left, Some(left))
    }
}

impl ExactSizeIterator for Iter<'_> {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::models::{ElModel, PointMass, SeedPlanar};

    fn point(mass: f64) -> Model {
        Model::PointMass(PointMass::new(2, mass, 0.0).unwrap())
    }

    #[test]
    fn a_shared_model_is_stored_once_and_read_for_every_follower() {
        let m = FollowerModels::shared(point(2.0), 5);
        assert_eq!((m.len(), m.stored().len(), m.is_shared()), (5, 1, true));
        assert!(m.iter().all(|x| *x == point(2.0)) && m.iter().len() == 5);
        assert_eq!(m[4], point(2.0));
    }

    #[test]
    fn models_given_each_keep_their_order_and_fold_when_all_equal() {
        let each = FollowerModels::each(vec![
            point(1.0),
            Model::SeedPlanar(SeedPlanar::default()),
            point(3.0),
        ]);
        assert_eq!(
            (each.len(), each.stored().len(), each.is_shared()),
            (3, 3, false)
        );
        let masses: Vec<f64> = each.iter().map(|m| m.theta()[0]).collect();
        assert_eq!(
            masses,
            [1.0, ElModel::theta(&SeedPlanar::default())[0], 3.0]
        );
        let same = FollowerModels::each(vec![point(1.0); 4]);
        assert_eq!(same, FollowerModels::shared(point(1.0), 4));
        assert!(FollowerModels::each(Vec::new()).is_empty());
    }

    #[test]
    #[should_panic(expected = "follower 3 of 3")]
    fn indexing_past_the_followers_panics() {
        let _ = &FollowerModels::shared(point(1.0), 3)[3];
    }
}
