//! Which instruction set the event loop runs with.
//!
//! The engine is built for the baseline x86-64 (SSE2), so that one build runs on every
//! x86-64 machine. The event loop is compiled a second time for the x86-64-v3 integer and
//! vector extensions (AVX2, BMI1/2, LZCNT, MOVBE: three-operand instructions, shifts and
//! bit scans without register shuffles) and chosen at run time when the CPU has them.
//! FMA is left out on purpose: without it no multiply-add can be fused, so both variants
//! round every operation alike and make bit-identical trajectories (tested).
//!
//! `GRAINFLOW_MD_ISA=baseline` in the environment forces the baseline loop (read once;
//! any other value means the automatic choice here, and the Python layer refuses values
//! other than `auto`, `baseline` and `x86-64-v3`).

use std::sync::OnceLock;

/// The instruction set of the event loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// SSE2 only (any x86-64, and every other architecture)
    Baseline,
    /// x86-64-v3 without FMA
    X86V3,
}

impl Isa {
    /// Every variant, in order of preference from the last.
    pub const ALL: [Isa; 2] = [Isa::Baseline, Isa::X86V3];

    /// The name reported to users and recorded with benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::X86V3 => "x86-64-v3",
        }
    }

    /// The instruction set `Simulation::run` uses on this machine (detected once).
    pub fn selected() -> Isa {
        self::selected()
    }

    /// Whether this CPU can run the loop of this instruction set.
    pub fn is_available(self) -> bool {
        self::available(self)
    }
}

/// The environment variable that can force the baseline loop.
pub const ISA_VARIABLE: &str = "GRAINFLOW_MD_ISA";

/// The instruction set `Simulation::run` uses on this machine (detected once).
pub(crate) fn selected() -> Isa {
    static SELECTED: OnceLock<Isa> = OnceLock::new();
    *SELECTED.get_or_init(|| {
        let forced =
            std::env::var(ISA_VARIABLE).is_ok_and(|v| v.trim().eq_ignore_ascii_case("baseline"));
        if !forced && available(Isa::X86V3) {
            Isa::X86V3
        } else {
            Isa::Baseline
        }
    })
}

/// Whether this CPU can run the loop of `isa`.
pub(crate) fn available(isa: Isa) -> bool {
    match isa {
        Isa::Baseline => true,
        Isa::X86V3 => has_v3(),
    }
}

#[cfg(target_arch = "x86_64")]
fn has_v3() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("bmi1")
        && std::arch::is_x86_feature_detected!("bmi2")
        && std::arch::is_x86_feature_detected!("lzcnt")
        && std::arch::is_x86_feature_detected!("movbe")
        && std::arch::is_x86_feature_detected!("popcnt")
        && std::arch::is_x86_feature_detected!("sse4.2")
}

#[cfg(not(target_arch = "x86_64"))]
fn has_v3() -> bool {
    false
}
