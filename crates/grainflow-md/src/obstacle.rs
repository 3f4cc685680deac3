//! A fixed obstacle: a sphere (a disk in 2D) held at rest in the box, the intruder of
//! self-phoresis (Supplemental Material, "Self-phoresis").
//!
//! `radius` is the distance of closest approach of a particle's centre to the obstacle's
//! centre (for an intruder of radius a, a + sigma/2): the surface the grain centres see,
//! where the boundary condition of the hydrodynamic theory applies. Collisions with it
//! follow one of three surface rules:
//! * `BounceBack`: v -> -v (no slip on average: the grains return the way they came);
//! * `Specular`: v -> v - 2 (v.n) n (perfect slip: the tangential velocity is kept);
//! * `Diffuse`: the grain is re-emitted from a wall at temperature `temperature`
//!   (Maxwell's diffuse reflection: the outgoing flux is the half-Maxwellian's, normal speed
//!   with density ~ v_n e^{-m v_n^2 / 2T}, tangential components Gaussian of variance T/m),
//!   drawing on the engine's RNG, so a run stays deterministic from its seed. The first two
//!   are elastic; the diffuse wall exchanges energy with the gas (measured: `energy`).
//!
//! The obstacle is held: it does not move. What holds it is measured exactly, as time
//! integrals of impulses (their sum over a time T, divided by T, is the mean force):
//! * `contact`: the impulses the grains deliver at contact, m (v - v');
//! * `potential`: the reaction of every impulse a potential step delivers to a grain
//!   (the obstacle sources W, so by Newton's third law it receives -m dv of each crossing
//!   or reflection at a step);
//!
//! and the matching torques about its centre. The lever arm is the grain's centre, so
//! that the grains' orbital angular momentum plus the obstacle's is conserved exactly
//! (the grains carry no spin).

use crate::error::SetupError;
use crate::measure::dot;
use crate::rng::Rng;

/// What a collision with the obstacle's surface does to the velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurfaceRule {
    /// v -> -v: no slip.
    BounceBack,
    /// v -> v - 2 (v.n) n: perfect slip.
    Specular,
    /// re-emitted thermally at the obstacle's `temperature` (module docstring).
    Diffuse,
}

impl SurfaceRule {
    /// Stable code in checkpoints.
    pub fn code(self) -> u64 {
        match self {
            SurfaceRule::BounceBack => 0,
            SurfaceRule::Specular => 1,
            SurfaceRule::Diffuse => 2,
        }
    }

    pub fn from_code(code: u64) -> Option<SurfaceRule> {
        match code {
            0 => Some(SurfaceRule::BounceBack),
            1 => Some(SurfaceRule::Specular),
            2 => Some(SurfaceRule::Diffuse),
            _ => None,
        }
    }

    /// Every rule, in the order of their codes.
    pub const ALL: [SurfaceRule; 3] = [
        SurfaceRule::BounceBack,
        SurfaceRule::Specular,
        SurfaceRule::Diffuse,
    ];

    /// The name bindings and configuration files spell the rule with: "bounce_back",
    /// "specular" or "diffuse".
    pub fn name(&self) -> &'static str {
        match self {
            SurfaceRule::BounceBack => "bounce_back",
            SurfaceRule::Specular => "specular",
            SurfaceRule::Diffuse => "diffuse",
        }
    }

    /// The rule of a `name()`; another name is a bad `obstacle_rule` parameter.
    pub fn from_name(name: &str) -> Result<SurfaceRule, SetupError> {
        SurfaceRule::ALL
            .into_iter()
            .find(|rule| rule.name() == name)
            .ok_or_else(|| {
                SetupError::bad(
                    "obstacle_rule",
                    format!(
                        "obstacle_rule must be 'bounce_back', 'specular' or 'diffuse', got {name:?}"
                    ),
                )
            })
    }

    /// The velocity after the collision of a particle with velocity v approaching the
    /// surface of outward normal n (v.n < 0); the diffuse wall re-emits at `thermal_speed`
    /// = sqrt(T / m) with the draws of `rng`.
    #[inline]
    pub fn bounce<const D: usize>(
        self,
        v: &[f64; D],
        n: &[f64; D],
        thermal_speed: f64,
        rng: &mut Rng,
    ) -> [f64; D] {
        match self {
            SurfaceRule::BounceBack => v.map(|c| -c),
            SurfaceRule::Specular => {
                let vn = dot(v, n);
                std::array::from_fn(|k| v[k] - 2.0 * vn * n[k])
            }
            SurfaceRule::Diffuse => {
                // tangential: a Gaussian vector less its normal part; normal: the flux-weighted
                // (Rayleigh) speed sqrt(-2 ln u) sqrt(T/m), u in (0, 1]
                let g: [f64; D] = std::array::from_fn(|_| thermal_speed * rng.normal());
                let gn = dot(&g, n);
                let speed = thermal_speed * (-2.0 * (1.0 - rng.uniform()).ln()).sqrt();
                std::array::from_fn(|k| g[k] - gn * n[k] + speed * n[k])
            }
        }
    }
}

/// A fixed sphere (disk) of contact radius `radius` centred at `centre`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle<const D: usize> {
    pub centre: [f64; D],
    pub radius: f64,
    pub rule: SurfaceRule,
    /// the wall's temperature, for the diffuse rule (the others ignore it)
    pub temperature: f64,
}

/// The time integrals of what the grains and the potential do to the held obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleImpulse<const D: usize> {
    /// sum of m (v - v') over the collisions with its surface
    pub contact: [f64; D],
    /// sum of -m dv over the potential steps crossed or reflected from
    pub potential: [f64; D],
    /// the torques of those impulses about the centre (lever arm: the grain's centre);
    /// in 2D only the third component is used
    pub contact_torque: [f64; 3],
    pub potential_torque: [f64; 3],
    /// collisions with the surface
    pub hits: u64,
    /// the kinetic energy the grains gave the surface, sum of m (v^2 - v'^2) / 2 (zero
    /// but for the diffuse wall)
    pub energy: f64,
}

impl<const D: usize> Default for ObstacleImpulse<D> {
    fn default() -> Self {
        ObstacleImpulse {
            contact: [0.0; D],
            potential: [0.0; D],
            contact_torque: [0.0; 3],
            potential_torque: [0.0; 3],
            hits: 0,
            energy: 0.0,
        }
    }
}

/// The obstacle and what it has received so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldObstacle<const D: usize> {
    pub obstacle: Obstacle<D>,
    pub impulse: ObstacleImpulse<D>,
}

/// r x J for a lever arm r and an impulse J (2D: the z component only).
#[inline]
pub(crate) fn moment<const D: usize>(r: &[f64; D], j: &[f64; D]) -> [f64; 3] {
    if D == 2 {
        [0.0, 0.0, r[0] * j[1] - r[1] * j[0]]
    } else {
        [
            r[1] * j[2] - r[2] * j[1],
            r[2] * j[0] - r[0] * j[2],
            r[0] * j[1] - r[1] * j[0],
        ]
    }
}

/// Time until a particle at separation d from the obstacle's centre (minimum image),
/// moving with velocity v, reaches the surface |d| = radius; None if it moves away or
/// misses. An approaching particle already (numerically) at the surface hits now.
#[inline]
pub(crate) fn hit_time<const D: usize>(d: &[f64; D], v: &[f64; D], radius: f64) -> Option<f64> {
    let b = dot(d, v);
    if b >= 0.0 {
        return None;
    }
    let c2 = dot(d, d) - radius * radius;
    if c2 <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - dot(v, v) * c2;
    if disc < 0.0 {
        return None;
    }
    Some(c2 / (-b + disc.sqrt())) // the stable root
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_surface_rules_conserve_energy_and_reverse_the_normal_velocity() {
        let v = [0.3, -1.2, 0.5];
        let n = [0.0, 0.6, 0.8];
        let mut rng = Rng::new(1);
        for rule in [SurfaceRule::BounceBack, SurfaceRule::Specular] {
            let w = rule.bounce(&v, &n, 1.0, &mut rng);
            assert!((dot(&w, &w) - dot(&v, &v)).abs() < 1e-15);
            assert!((dot(&w, &n) + dot(&v, &n)).abs() < 1e-15);
        }
        let w = SurfaceRule::Specular.bounce(&v, &n, 1.0, &mut rng);
        let tangential = |u: &[f64; 3]| {
            let un = dot(u, &n);
            [u[0] - un * n[0], u[1] - un * n[1], u[2] - un * n[2]]
        };
        let (a, b) = (tangential(&v), tangential(&w));
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-15)); // slip: tangential kept
        assert_eq!(
            SurfaceRule::BounceBack.bounce(&v, &n, 1.0, &mut rng),
            [-0.3, 1.2, -0.5]
        );
    }

    #[test]
    fn the_diffuse_wall_emits_the_half_maxwellian_flux_at_its_temperature() {
        // outgoing flux of a wall at T = 2 (m = 1): <v_n> = sqrt(pi T / 2), <v_n^2> = 2 T,
        // tangential <v_t^2> = T, independent of the incoming velocity
        let (n, v) = ([0.0, 0.6, 0.8], [0.3, -1.2, -0.5]);
        let mut rng = Rng::new(7);
        let samples = 200_000;
        let (mut vn, mut vn2, mut vt2) = (0.0, 0.0, 0.0);
        for _ in 0..samples {
            let w = SurfaceRule::Diffuse.bounce(&v, &n, 2f64.sqrt(), &mut rng);
            let a = dot(&w, &n);
            assert!(a > 0.0);
            vn += a;
            vn2 += a * a;
            vt2 += dot(&w, &w) - a * a;
        }
        let s = samples as f64;
        assert!((vn / s - (std::f64::consts::PI).sqrt()).abs() < 0.01);
        assert!((vn2 / s - 4.0).abs() < 0.03);
        assert!((vt2 / s / 2.0 - 2.0).abs() < 0.03); // two tangential directions in 3D
    }

    #[test]
    fn a_surface_rule_is_named_and_found_by_its_name() {
        for rule in SurfaceRule::ALL {
            assert_eq!(SurfaceRule::from_name(rule.name()), Ok(rule));
            assert_eq!(SurfaceRule::from_code(rule.code()), Some(rule));
        }
        assert_eq!(SurfaceRule::BounceBack.name(), "bounce_back");
        assert_eq!(SurfaceRule::Specular.name(), "specular");
        let err = SurfaceRule::from_name("bounce-back").unwrap_err();
        assert_eq!(err.code(), "bad_parameter");
        assert_eq!(
            err.to_string(),
            "obstacle_rule must be 'bounce_back', 'specular' or 'diffuse', got \"bounce-back\""
        );
    }

    #[test]
    fn hit_time_is_the_first_contact() {
        // from x = -5 towards a sphere of radius 2 at the origin, head on: t = 3
        assert!((hit_time(&[-5.0, 0.0, 0.0], &[1.0, 0.0, 0.0], 2.0).unwrap() - 3.0).abs() < 1e-14);
        // offset by 1.5: contact at x = -sqrt(4 - 2.25)
        let t = hit_time(&[-5.0, 1.5, 0.0], &[1.0, 0.0, 0.0], 2.0).unwrap();
        assert!((t - (5.0 - (4.0f64 - 2.25).sqrt())).abs() < 1e-14);
        assert_eq!(hit_time(&[-5.0, 2.5, 0.0], &[1.0, 0.0, 0.0], 2.0), None); // misses
        assert_eq!(hit_time(&[5.0, 0.0, 0.0], &[1.0, 0.0, 0.0], 2.0), None); // moves away
        assert_eq!(moment(&[1.0, 0.0], &[0.0, 2.0]), [0.0, 0.0, 2.0]);
    }
}
