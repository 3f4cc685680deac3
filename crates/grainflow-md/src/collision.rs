//! Collision rules: the change of the normal relative velocity at contact.
//!
//! A rule is a type parameter of `Simulation<R>`, resolved at compile time, so the hot
//! loop pays nothing for the choice. Every rule conserves momentum: at contact, with s the
//! unit vector from disk i to disk j and g_n = (v_i - v_j) . s > 0 (approaching),
//!     v_i' = v_i - b s,   v_j' = v_j + b s,   b = `normal_change(g_n)`.

use crate::params::Params;

/// What a collision does to the normal relative velocity.
pub trait CollisionRule: Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// The rule for these parameters (already checked by the engine).
    fn from_params(params: &Params) -> Self;
    /// The velocity change b along s of an approaching pair with normal velocity g_n > 0.
    fn normal_change(&self, gn: f64) -> f64;
}

/// The Delta model (Brito, Risso, Soto): inelastic with restitution alpha, plus a kick
/// Delta that injects energy, b = (1 + alpha)/2 g_n + Delta (the Supplemental Material's
/// `v2* = v1 + ...` corrected to `v2* = v2 + ...`, which conserves momentum).
#[derive(Debug, Clone, PartialEq)]
pub struct DeltaRule {
    half_one_plus_alpha: f64,
    delta: f64,
}

impl CollisionRule for DeltaRule {
    fn from_params(params: &Params) -> Self {
        DeltaRule {
            half_one_plus_alpha: 0.5 * (1.0 + params.alpha),
            delta: params.delta,
        }
    }
    #[inline(always)]
    fn normal_change(&self, gn: f64) -> f64 {
        self.half_one_plus_alpha * gn + self.delta
    }
}

/// Elastic hard disks, b = g_n (energy conserving; the Delta rule with alpha = 1,
/// Delta = 0, bit for bit).
#[derive(Debug, Clone, PartialEq)]
pub struct Elastic;

impl CollisionRule for Elastic {
    fn from_params(_: &Params) -> Self {
        Elastic
    }
    #[inline(always)]
    fn normal_change(&self, gn: f64) -> f64 {
        gn
    }
}
