//! The same tract kernels for every ONNX model on every x86-64 machine with AVX2 and FMA.
//!
//! tract picks its matrix-product and activation kernels from the instruction sets the CPU
//! offers, and kernels of different widths add up their products in different orders, so one
//! model given one observation returned other last bits of its action on a machine with
//! AVX-512 than on one without: the committed state baseline scored 2.359 on the CI gate's 64
//! chains on an AVX-512 machine and 2.312 on an AVX2 one, and the vision baseline 1.406 and
//! 1.438 (measured 2026-12-24). A CI verdict must not depend on which machine ran it, so tract
//! is told to leave the instruction sets past AVX2 + FMA out of its choice. Every x86-64
//! machine with AVX2 and FMA (Intel since 2013, AMD since 2015) then runs the same kernels;
//! one without them, or another architecture, runs others and may differ in the last bits.
//! A `TRACT_CPU_ISA` in the environment still wins (tract's own knob, for whoever wants the
//! widest kernels on their machine), and [`kernel_isa`] says what a process uses.

use std::sync::OnceLock;

/// What tract leaves out of its kernel choice on x86-64 (its `TRACT_CPU_ISA` syntax): every
/// instruction set past AVX2 + FMA.
pub const X86_LEFT_OUT: &str = "-avx512f,-avx512vnni,-avx512fp16,-avxvnni,-amx-int8,-amx-bf16";

/// Pins tract's kernel choice for this process, before its first model is optimized (tract
/// probes the CPU once per process and keeps the answer). Idempotent.
pub(crate) fn pin() -> Result<(), String> {
    static PINNED: OnceLock<Result<(), String>> = OnceLock::new();
    PINNED
        .get_or_init(|| {
            if cfg!(target_arch = "x86_64") {
                // Below the environment in tract's order of sources, so `TRACT_CPU_ISA` set
                // by the user is still the one that counts.
                tract_onnx::tract_core::knobs::set_config_global("TRACT_CPU_ISA", X86_LEFT_OUT)
                    .map_err(|e| format!("pinning tract's kernels: {e:#}"))
            } else {
                Ok(())
            }
        })
        .clone()
}

/// The instruction sets tract's kernels use in this process, as tract names them (for example
/// `x86_64,avx,avx2,fma,f16c`), after pinning them.
pub fn kernel_isa() -> Result<String, String> {
    pin()?;
    Ok(format!(
        "{:?}",
        tract_onnx::tract_core::tract_linalg::isa::native()
    ))
}
