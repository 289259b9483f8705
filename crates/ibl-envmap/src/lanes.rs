//! Which SIMD path a batch of environment draws or lookups runs on, chosen at run time.
//!
//! A batch steps `N` samples through each stage together (table searches, cell → direction,
//! texel fetches) instead of one sample's whole chain after another, so the CPU finds `N`
//! independent chains side by side and the arithmetic of a stage is one vector operation
//! over the lanes. The kernels are written once over `N` lanes (arrays the compiler keeps
//! in vector registers) and instantiated per instruction set inside functions compiled for
//! it: 8 lanes with AVX2 + FMA, 4 with SSE2, and the scalar calls themselves otherwise. Every
//! path computes each lane with the scalar code's operations in the scalar code's order
//! (Rust never contracts `a*b + c` into an FMA), so results are bit-identical to the scalar
//! calls on every path (tested).

/// A batch path: lanes per step and the instruction set they are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lanes {
    /// 8 lanes, AVX2 and FMA (x86-64).
    Avx2,
    /// 4 lanes, SSE2 (any x86-64).
    Sse2,
    /// The scalar calls, one sample at a time (any CPU).
    Scalar,
}

impl Lanes {
    /// The widest path this CPU runs.
    #[inline]
    pub fn detect() -> Lanes {
        if Lanes::Avx2.supported() {
            Lanes::Avx2
        } else if Lanes::Sse2.supported() {
            Lanes::Sse2
        } else {
            Lanes::Scalar
        }
    }

    /// The widest path this CPU runs whose lanes a batch of `len` fills (a padding lane
    /// costs as much as a real one), the scalar calls for a single sample.
    #[inline]
    pub fn for_len(len: usize) -> Lanes {
        [Lanes::Avx2, Lanes::Sse2]
            .into_iter()
            .find(|l| l.width() <= len && l.supported())
            .unwrap_or(Lanes::Scalar)
    }

    /// Whether this CPU runs the path.
    #[inline]
    pub fn supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Lanes::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Lanes::Sse2 => std::arch::is_x86_feature_detected!("sse2"),
            #[cfg(not(target_arch = "x86_64"))]
            Lanes::Avx2 | Lanes::Sse2 => false,
            Lanes::Scalar => true,
        }
    }

    /// Samples per step.
    pub fn width(self) -> usize {
        match self {
            Lanes::Avx2 => 8,
            Lanes::Sse2 => 4,
            Lanes::Scalar => 1,
        }
    }
}

/// A batch computation, written once over `N` lanes.
pub(crate) trait Batch {
    /// Runs the batch `N` lanes at a time.
    fn lanes<const N: usize>(self);
    /// Runs it with the scalar calls.
    fn scalar(self);
}

/// Runs `b` on `lanes` (on the scalar calls where this CPU lacks that path).
#[inline]
pub(crate) fn dispatch(lanes: Lanes, b: impl Batch) {
    if !lanes.supported() {
        return b.scalar();
    }
    match lanes {
        // SAFETY: the CPU supports the path (checked above).
        #[cfg(target_arch = "x86_64")]
        Lanes::Avx2 => unsafe { on_avx2(b) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Lanes::Sse2 => unsafe { on_sse2(b) },
        _ => b.scalar(),
    }
}

/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn on_avx2(b: impl Batch) {
    b.lanes::<8>()
}

/// # Safety
/// The CPU must support SSE2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
unsafe fn on_sse2(b: impl Batch) {
    b.lanes::<4>()
}

/// `out[i] = f(input[i])` computed `N` elements per call of `f`; the last, partial chunk is
/// padded with copies of its first element and only its real lanes are kept, so every
/// element goes through the lane kernel.
///
/// # Panics
/// If `input` and `out` differ in length.
#[inline(always)]
pub(crate) fn chunked<const N: usize, I: Copy, O: Copy>(
    input: &[I],
    out: &mut [O],
    f: impl Fn([I; N]) -> [O; N],
) {
    assert_eq!(
        input.len(),
        out.len(),
        "a batch's inputs and outputs differ in length"
    );
    for (i, o) in input.chunks(N).zip(out.chunks_mut(N)) {
        o.copy_from_slice(&f(padded(i))[..o.len()]);
    }
}

/// The `N` lanes of a chunk of at most `N` elements (and at least one), padded with copies of
/// its first element.
#[inline(always)]
pub(crate) fn padded<const N: usize, T: Copy>(chunk: &[T]) -> [T; N] {
    std::array::from_fn(|l| chunk[if l < chunk.len() { l } else { 0 }])
}

/// `a.map(f)` as a plain loop that is always inlined: `[T; N]::map` goes through an
/// out-of-line `try_map` (5.7 % of a render's profile: a call per lane, outside the kernel's
/// instruction set).
#[inline(always)]
pub(crate) fn each<const N: usize, T: Copy, U: Copy + Default>(
    a: &[T; N],
    f: impl Fn(T) -> U,
) -> [U; N] {
    ibl_core::lanes::each(|l| f(a[l]))
}
