//! Mirror symmetry as rsl_rl's symmetry extension uses it (Mittal et al.,
//! "Symmetry considerations for learning task symmetric robot policies",
//! 2024): a robot with a left–right mirror should answer a mirrored
//! observation with the mirrored action. The mirror loss
//! `c · mean‖μ(M_o o) − M_a μ(o)‖²` (the target held fixed) teaches the
//! actor that, so a skill learned on one side (turning left) carries over
//! to the other.
//!
//! The maps come from the task; the learner sees only signed permutations.

use serde::{Deserialize, Serialize};

/// `y[i] = sign[i] · x[index[i]]`: how a mirror moves and flips the
/// numbers of one row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SignedPermutation {
    pub index: Vec<usize>,
    pub sign: Vec<f32>,
}

impl SignedPermutation {
    pub fn dim(&self) -> usize {
        self.index.len()
    }

    /// Mirrors every row of `x` (rows of `dim` numbers) into `out`.
    pub fn apply_rows(&self, x: &[f32], out: &mut [f32]) {
        let d = self.dim();
        for (row, mirrored) in x.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
            for i in 0..d {
                mirrored[i] = self.sign[i] * row[self.index[i]];
            }
        }
    }

    /// Whether mirroring twice is the identity, as a reflection's must be.
    pub fn is_involution(&self) -> bool {
        let d = self.dim();
        self.sign.len() == d
            && (0..d).all(|i| {
                let j = self.index[i];
                j < d && self.index[j] == i && self.sign[i] * self.sign[j] == 1.0
            })
    }
}

/// The observation and action mirrors of one task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Symmetry {
    pub observation: SignedPermutation,
    pub action: SignedPermutation,
}

#[derive(Debug, thiserror::Error)]
pub enum SymmetryError {
    #[error("the {what} mirror has {got} entries, the learner {want}")]
    Size {
        what: &'static str,
        got: usize,
        want: usize,
    },
    #[error("the {0} mirror is not a reflection (mirroring twice must give the input back)")]
    NotInvolution(&'static str),
}

impl Symmetry {
    /// Checks the maps against the learner's sizes.
    pub fn check(&self, observations: usize, actions: usize) -> Result<(), SymmetryError> {
        for (what, map, want) in [
            ("observation", &self.observation, observations),
            ("action", &self.action, actions),
        ] {
            if map.dim() != want || map.sign.len() != want {
                return Err(SymmetryError::Size {
                    what,
                    got: map.dim(),
                    want,
                });
            }
            if !map.is_involution() {
                return Err(SymmetryError::NotInvolution(what));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_swap_with_a_sign_is_a_reflection_and_a_cycle_is_not() {
        let swap = SignedPermutation {
            index: vec![1, 0, 2],
            sign: vec![1.0, 1.0, -1.0],
        };
        assert!(swap.is_involution());
        let mut out = [0.0; 6];
        swap.apply_rows(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &mut out);
        assert_eq!(out, [2.0, 1.0, -3.0, 5.0, 4.0, -6.0]);
        let cycle = SignedPermutation {
            index: vec![1, 2, 0],
            sign: vec![1.0; 3],
        };
        assert!(!cycle.is_involution());
        // A swapped pair must share its sign, or mirroring twice flips it.
        let odd = SignedPermutation {
            index: vec![1, 0],
            sign: vec![1.0, -1.0],
        };
        assert!(!odd.is_involution());
    }
}
