//! The instruction set the engine's hot loops run with.
//!
//! The engine is built for baseline x86-64 (SSE2), so that one binary runs
//! on any x86-64 machine. Its hot loops (the pair pass, the wall and mesh
//! contacts, the drift and turn, the list build) are compiled a second
//! time with AVX2 (with BMI1, BMI2, LZCNT and POPCNT: x86-64-v3
//! without FMA) and chosen at run time where the CPU has them; elsewhere,
//! and on other architectures, the baseline code runs.
//!
//! The results are bitwise the same either way. AVX2 changes how the same
//! floating-point operations are encoded (three-operand VEX forms, so fewer
//! register copies and spills) and lets the compiler pack independent
//! operations into one register; each is still one IEEE-754 operation on
//! the same operands in the same order. FMA is deliberately left off: Rust
//! never fuses a·b + c into one rounding on its own, and without the
//! feature no fused instruction can appear at all, so nothing rounds
//! differently. The engine's tests run both builds and compare the state
//! bytes (`avx2_and_baseline_builds_give_the_same_bits_*` in `tests/`);
//! [`force_baseline`] lets a benchmark or a test pick the baseline.

use std::sync::atomic::{AtomicBool, Ordering};

static FORCED_BASELINE: AtomicBool = AtomicBool::new(false);

/// Run the baseline code even where the CPU has AVX2 (`false`: choose by
/// the CPU again). Results do not depend on it; only speed does.
pub fn force_baseline(on: bool) {
    FORCED_BASELINE.store(on, Ordering::Relaxed);
}

/// Whether the hot loops run their AVX2 build now.
#[inline]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !FORCED_BASELINE.load(Ordering::Relaxed) && detected()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The name of the instruction set the hot loops run with now.
pub fn active() -> &'static str {
    if avx2() { "avx2" } else { "baseline" }
}

#[cfg(target_arch = "x86_64")]
fn detected() -> bool {
    static DETECTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DETECTED.get_or_init(|| {
        std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("bmi1")
            && std::is_x86_feature_detected!("bmi2")
            && std::is_x86_feature_detected!("lzcnt")
            && std::is_x86_feature_detected!("popcnt")
    })
}

/// Run `f` compiled for AVX2 where the CPU has it ([`avx2`]), else as
/// built. Pass the closure marked `#[inline(always)]`
/// (`best(#[inline(always)] || …)`): only code inlined into the AVX2 frame
/// gets the AVX2 encoding, and an unmarked closure was compiled apart, as
/// baseline code (objdump of the drift showed a 14-instruction frame that
/// only called it). What `f` reaches through a pointer or `dyn` (the walls'
/// probes) stays baseline too.
#[inline(always)]
pub(crate) fn best<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: `avx2` checked every feature `with_avx2` enables.
        return unsafe { with_avx2(f) };
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,bmi1,bmi2,lzcnt,popcnt")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Run `f` with the AVX2 build and again with the baseline build, for the
/// tests that compare the two: `Some((avx2, baseline))`, or `None` where the
/// CPU has no AVX2 (there is one build only, nothing to compare). Sets the
/// process-wide choice, so a test binary should hold one such test; the
/// choice goes back to the CPU afterwards.
pub fn with_each_build<T>(mut f: impl FnMut() -> T) -> Option<(T, T)> {
    force_baseline(false);
    if !avx2() {
        return None;
    }
    let fast = f();
    force_baseline(true);
    let base = f();
    force_baseline(false);
    Some((fast, base))
}
