//! the vector kernels, apart from what the code means: the lane arithmetic of batches
//! ([`lanes`]), the block loop of the spectral step ([`blocks`]) and the one choice of the
//! instruction set.
//!
//! a [`Kernel`] is chosen once per run, at its start, by [`active`]: the best one the CPU has
//! ([`Kernel::detect`]) unless the portable scalar reference is forced, by [`force`] or by
//! the environment variable `DRILLOPT_KERNEL=portable|auto` (read at the start of each run
//! while [`force`] has not been called). the run then goes through [`dispatch`], which
//! compiles its time loop for that kernel.
//!
//! - `avx2`: the time loop compiled for AVX2 (the batch lanes in one register), the block loop
//!   with AVX2 and FMA;
//! - `portable`: plain Rust, the scalar reference.
//!
//! the AVX2 block loop fuses multiply-adds, the portable one does not: the two kernels agree
//! to round-off. within one kernel a realization gives the same bits alone, in a batch and on
//! any number of threads.

use std::sync::atomic::{AtomicU8, Ordering};

use crate::error::{DrillError, Result};

pub mod blocks;
pub mod lanes;

/// an instruction set the engine is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// plain Rust: the scalar reference, on any CPU.
    Portable,
    /// x86-64 with AVX2 and FMA.
    Avx2,
}

impl Kernel {
    /// the best kernel of this CPU (AVX-512 measured no faster than AVX2 here).
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Kernel::Avx2;
            }
        }
        Kernel::Portable
    }

    /// `"portable"` or `"avx2"`.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
        }
    }
}

/// what a run may ask for: the best kernel of the CPU or the portable reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    Auto,
    Portable,
}

impl std::str::FromStr for Choice {
    type Err = DrillError;

    /// `"auto"` or `"portable"`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Choice::Auto),
            "portable" => Ok(Choice::Portable),
            other => Err(DrillError::invalid(
                "kernel",
                format!("must be \"auto\" or \"portable\", got {other:?}"),
            )),
        }
    }
}

/// the name of the environment variable read by [`active`].
pub const ENV: &str = "DRILLOPT_KERNEL";

/// the process-wide choice: none yet (follow [`ENV`]), auto or portable.
static FORCED: AtomicU8 = AtomicU8::new(0);

/// sets the kernel of the runs started from now on, for the whole process (over [`ENV`]).
pub fn force(choice: Choice) {
    let code = match choice {
        Choice::Auto => 1,
        Choice::Portable => 2,
    };
    FORCED.store(code, Ordering::Relaxed);
}

/// the kernel a run started now uses; an invalid [`ENV`] is an error.
pub fn active() -> Result<Kernel> {
    let choice = match FORCED.load(Ordering::Relaxed) {
        1 => Choice::Auto,
        2 => Choice::Portable,
        _ => match std::env::var(ENV) {
            Err(_) => Choice::Auto,
            Ok(v) => v.parse().map_err(|_| {
                DrillError::invalid(ENV, format!("must be \"auto\" or \"portable\", got {v:?}"))
            })?,
        },
    };
    Ok(match choice {
        Choice::Auto => Kernel::detect(),
        Choice::Portable => Kernel::Portable,
    })
}

/// work compiled for the kernel that runs it: [`Task::run`] must be `#[inline(always)]`, so
/// that [`dispatch`] compiles it (and what it inlines) inside the kernel's function.
pub trait Task {
    type Output;
    fn run(self, kernel: Kernel) -> Self::Output;
}

/// runs `task` compiled for `kernel`: the one place where the engine enters code compiled for
/// an instruction set that the CPU may lack.
#[inline]
pub fn dispatch<T: Task>(kernel: Kernel, task: T) -> T::Output {
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Kernel::Avx2` is only ever chosen when the CPU has AVX2 (Kernel::detect).
        Kernel::Avx2 => unsafe { run_avx2(task) },
        _ => task.run(Kernel::Portable),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<T: Task>(task: T) -> T::Output {
    task.run(Kernel::Avx2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_parse_and_bad_names_are_invalid_parameters() {
        assert_eq!("auto".parse::<Choice>().unwrap(), Choice::Auto);
        assert_eq!("portable".parse::<Choice>().unwrap(), Choice::Portable);
        assert!(matches!(
            "avx512".parse::<Choice>(),
            Err(DrillError::InvalidParameter { .. })
        ));
        assert_eq!(Kernel::Portable.name(), "portable");
    }
}
