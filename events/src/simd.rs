//! Kernels compiled twice, for plain x86-64 and for AVX2, the one to run chosen once per call
//! by the CPU's features: the release build targets plain x86-64, where the compiler
//! vectorises with SSE2 only. No fused multiply-add is enabled, so both versions do the same
//! operations in the same order and give the same bits (the same estimates on any machine).

/// `with_avx2! { fn name(args) -> ret = portable; }` defines `name`, which runs `portable`
/// (an `#[inline(always)]` function of the same signature) compiled with AVX2 when the CPU
/// has it, as it is otherwise. Exported for the crates above this one (`eventpro_events::with_avx2`).
#[macro_export]
macro_rules! with_avx2 {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $portable:ident;) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $portable($($arg),*)
                }
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, just checked.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $portable($($arg),*)
        }
    };
}
