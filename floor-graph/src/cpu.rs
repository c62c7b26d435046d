//! Run-time choice of the instruction set a hot kernel is compiled for.
//!
//! The workspace builds for the plain x86-64 baseline (SSE2), so that every x86-64 CPU runs
//! its binaries. A hot kernel is written once, generic over an [`Isa`], as a [`Kernel`];
//! [`dispatch`] runs it compiled for [`X86V3`] (AVX2, FMA, BMI1/2, LZCNT: the x86-64-v3
//! level) when the CPU has those features, else compiled for [`Baseline`]. The CPU is asked
//! once (`cpuid`, through the `cpufeatures` crate) and the answer is cached. On every other
//! architecture (the embedded targets) only [`Baseline`] exists and [`dispatch`] is a plain
//! call.
//!
//! Why a trait and not a closure: the kernel's body must be inlined into the function that
//! carries `#[target_feature]`, or it is compiled for the baseline after all. A
//! `#[inline(always)]` [`Kernel::run`] guarantees that; a closure is only inlined when the
//! compiler's heuristics agree. Calls the body makes to functions that are not inlined run
//! baseline code; [`Isa::call`] runs a sub-kernel compiled for the same `Isa`.
//!
//! All of this crate's `unsafe` is here: calling a `#[target_feature]` function is sound
//! once the CPU is known to have the features, and [`X86V3`] is that knowledge as a type
//! (its only constructor asks the CPU).

/// An instruction set a [`Kernel`] is compiled for. Sealed: [`Baseline`] and, on x86-64,
/// [`X86V3`].
pub trait Isa: Copy + sealed::Sealed {
    /// `a * b + c`, rounded once (fused) where this `Isa` has FMA and this crate links `std`
    /// (feature `std`: `core` cannot express a fused multiply-add), else rounded twice.
    /// Results differ in the last bits between the two.
    fn mul_add(self, a: f32, b: f32, c: f32) -> f32;

    /// Whether [`Isa::mul_add`] is fused.
    fn fused(self) -> bool;

    /// `kernel` compiled for this `Isa`, asked to stay a function of its own (register
    /// allocation, code size) inside a dispatched kernel: out of line in the [`Baseline`]
    /// compilation; in the [`X86V3`] one the optimiser may still inline it.
    fn call<K: Kernel>(self, kernel: K) -> K::Output;

    /// The [`X86V3`] token if this is that `Isa`: the proof that intrinsics of that level
    /// may be called. Constant for each `Isa`, so a branch on it costs nothing.
    #[cfg(target_arch = "x86_64")]
    fn x86_v3(self) -> Option<X86V3>;
}

/// A computation compiled once per [`Isa`] and run through [`dispatch`].
pub trait Kernel {
    /// What the computation returns.
    type Output;

    /// The computation. Implement it `#[inline(always)]`, and keep what it calls inlined
    /// (or behind [`Isa::call`]): only inlined code is compiled for `isa`.
    fn run<I: Isa>(self, isa: I) -> Self::Output;
}

/// The target's baseline: whatever the build's target and `-C target-feature` flags allow.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Baseline;

impl sealed::Sealed for Baseline {}

impl Isa for Baseline {
    #[inline(always)]
    fn mul_add(self, a: f32, b: f32, c: f32) -> f32 {
        crate::math::mul_add(a, b, c)
    }

    #[inline(always)]
    fn fused(self) -> bool {
        cfg!(all(feature = "std", target_feature = "fma"))
    }

    #[inline]
    fn call<K: Kernel>(self, kernel: K) -> K::Output {
        call_baseline(kernel)
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn x86_v3(self) -> Option<X86V3> {
        None
    }
}

#[inline(never)]
fn call_baseline<K: Kernel>(kernel: K) -> K::Output {
    kernel.run(Baseline)
}

/// Runs `kernel` compiled for the best [`Isa`] this CPU has: [`X86V3`] on an x86-64 CPU
/// with its features (and an OS that saves the AVX registers), else [`Baseline`].
///
/// The two compilations compute the same thing, except where a kernel asks for
/// [`Isa::mul_add`]: fused on [`X86V3`] with feature `std`, so such results depend on the
/// CPU in the last bits (as they depended on the build's target CPU before run-time
/// selection).
#[inline]
pub fn dispatch<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = X86V3::detect() {
        return v3.run(kernel);
    }
    kernel.run(Baseline)
}

#[cfg(target_arch = "x86_64")]
pub use x86::X86V3;

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use super::{Isa, Kernel};

    // The features of `ENABLE` below, asked of the CPU once and cached (a relaxed atomic
    // load afterwards). With `-C target-cpu=x86-64-v3` or `native` they are known at compile
    // time and the check folds away.
    cpufeatures::new!(
        v3_features,
        "avx2",
        "fma",
        "bmi1",
        "bmi2",
        "lzcnt",
        "popcnt"
    );

    /// The x86-64-v3 features the dispatched kernels are compiled with: AVX2 (and the AVX,
    /// SSE4.2, ... it implies), FMA, BMI1, BMI2, LZCNT, POPCNT. MOVBE, F16C and XSAVE, the
    /// rest of the level, give these kernels nothing.
    macro_rules! v3_target_feature {
        ($item:item) => {
            #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
            $item
        };
    }

    /// The x86-64-v3 level, and the proof that this CPU has it: the only way to get a value
    /// is [`X86V3::detect`], which asks the CPU.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct X86V3(());

    impl X86V3 {
        /// `Some` if this CPU (and its OS) supports AVX2, FMA, BMI1, BMI2, LZCNT and
        /// POPCNT. Cached after the first call.
        #[inline]
        pub fn detect() -> Option<Self> {
            v3_features::get().then_some(Self(()))
        }

        /// `kernel` compiled for this level.
        #[inline]
        pub fn run<K: Kernel>(self, kernel: K) -> K::Output {
            // SAFETY: `self` exists, so `detect` found every feature `run_v3` is compiled
            // with on this CPU; `run_v3` has no other precondition.
            unsafe { run_v3(kernel, self) }
        }
    }

    v3_target_feature! {
        #[inline]
        fn run_v3<K: Kernel>(kernel: K, isa: X86V3) -> K::Output {
            kernel.run(isa)
        }
    }

    v3_target_feature! {
        #[inline(never)]
        fn call_v3<K: Kernel>(kernel: K, isa: X86V3) -> K::Output {
            kernel.run(isa)
        }
    }

    impl super::sealed::Sealed for X86V3 {}

    impl Isa for X86V3 {
        #[inline(always)]
        fn mul_add(self, a: f32, b: f32, c: f32) -> f32 {
            // Inlined into a function compiled with FMA, `f32::mul_add` is one `vfmadd`.
            #[cfg(feature = "std")]
            {
                a.mul_add(b, c)
            }
            #[cfg(not(feature = "std"))]
            {
                a * b + c
            }
        }

        #[inline(always)]
        fn fused(self) -> bool {
            cfg!(feature = "std")
        }

        #[inline]
        fn call<K: Kernel>(self, kernel: K) -> K::Output {
            // SAFETY: `self` proves the CPU has every feature `call_v3` is compiled with.
            unsafe { call_v3(kernel, self) }
        }

        #[inline(always)]
        fn x86_v3(self) -> Option<X86V3> {
            Some(self)
        }
    }
}

mod sealed {
    pub trait Sealed {}
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `a * b + c` through [`Isa::mul_add`].
    struct MulAdd(f32, f32, f32);

    impl Kernel for MulAdd {
        type Output = f32;

        #[inline(always)]
        fn run<I: Isa>(self, isa: I) -> f32 {
            isa.mul_add(self.0, self.1, self.2)
        }
    }

    /// `(1 + e) (1 - e) - 1`: `-e^2` rounded once, `0` rounded twice.
    fn expected(fused: bool) -> f32 {
        if fused {
            -f32::EPSILON * f32::EPSILON
        } else {
            0.0
        }
    }

    const CASE: MulAdd = MulAdd(1.0 + f32::EPSILON, 1.0 - f32::EPSILON, -1.0);

    #[test]
    fn each_isa_fuses_only_where_it_says() {
        assert_eq!(Baseline.call(CASE), expected(Baseline.fused()));
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = X86V3::detect() {
            assert_eq!(v3.call(CASE), expected(v3.fused()));
            assert_eq!(v3.run(CASE), expected(v3.fused()));
        }
    }

    #[test]
    fn dispatch_picks_the_detected_isa() {
        #[cfg(target_arch = "x86_64")]
        let fused = X86V3::detect().map_or(Baseline.fused(), Isa::fused);
        #[cfg(not(target_arch = "x86_64"))]
        let fused = Baseline.fused();
        assert_eq!(dispatch(CASE), expected(fused));
    }
}
