//! The dynamic filter's own element-wise loops (placing the sigma points,
//! means, deviations, weighting) under the widest vector instructions of
//! the CPU it runs on, through faer's SIMD dispatch (`pulp`): AVX2 where
//! the CPU has it, else the build's baseline.
//!
//! The loops keep their operations and their order: no reduction is
//! reassociated and nothing is contracted into a fused multiply-add (Rust
//! never does either by itself), so every entry has the bits of the
//! baseline build. Only the width of the lanes changes.

/// Run `f` compiled for the CPU's widest instruction set. Only code
/// inlined into the dispatched function gets the wider instructions, so the
/// closure is marked `#[inline(always)]` at each call, and what it calls
/// is small, generic or `#[inline(always)]` itself.
#[inline(always)]
pub(crate) fn wide<R>(f: impl FnOnce() -> R) -> R {
    pulp::Arch::new().dispatch(f)
}
