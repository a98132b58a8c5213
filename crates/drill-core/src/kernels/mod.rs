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
//! - `avx512`: the time loop compiled for AVX-512 (eight batch lanes in one register), the
//!   block loop and the norm kernel with AVX-512 and FMA;
//! - `avx2`: the time loop compiled for AVX2 (four batch lanes, one register), the block loop
//!   and the norm kernel with AVX2 and FMA;
//! - `portable`: plain Rust, the scalar reference.
//!
//! the vector block loops fuse multiply-adds, the portable one does not: the portable kernel
//! agrees with the others to round-off. `avx512` and `avx2` run the same operations lane by
//! lane, so they give the same bits. within one kernel a realization gives the same bits
//! alone, in a batch and on any number of threads.

use std::sync::atomic::{AtomicU8, Ordering};

use crate::error::{DrillError, Result};

pub mod blocks;
pub mod forms;
pub mod lanes;

/// an instruction set the engine is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// plain Rust: the scalar reference, on any CPU.
    Portable,
    /// x86-64 with AVX2 and FMA.
    Avx2,
    /// x86-64 with AVX-512 (F, DQ, VL, BW) besides AVX2 and FMA: the same arithmetic as
    /// [`Kernel::Avx2`] (the same bits), eight lanes to a register.
    Avx512,
}

impl Kernel {
    /// the best kernel of this CPU.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                if has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx512bw") {
                    return Kernel::Avx512;
                }
                return Kernel::Avx2;
            }
        }
        Kernel::Portable
    }

    /// `"portable"`, `"avx2"` or `"avx512"`.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }

    /// whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        matches!(
            (self, Kernel::detect()),
            (Kernel::Portable, _) | (_, Kernel::Avx512) | (Kernel::Avx2, Kernel::Avx2)
        )
    }

    /// the realizations a Monte Carlo batch integrates together with this kernel: one
    /// register of lanes (eight with AVX-512, four with AVX2), four lanes for the portable
    /// loop. eight lanes in two AVX2 registers need twice the registers for the law's and
    /// Newton's lane values, of which AVX2 has half as many: they spill (13 modes on an AMD
    /// EPYC with AVX2: four lanes 1.16 times faster on one thread, 1.08 on two).
    pub fn batch(self) -> usize {
        match self {
            Kernel::Portable | Kernel::Avx2 => 4,
            Kernel::Avx512 => 8,
        }
    }
}

/// what a run may ask for: the best kernel of the CPU, the AVX2 kernel (on a CPU that has
/// it) or the portable reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    Auto,
    Avx2,
    Portable,
}

const CHOICES: &str = "must be \"auto\", \"avx2\" or \"portable\"";

impl std::str::FromStr for Choice {
    type Err = DrillError;

    /// `"auto"`, `"avx2"` or `"portable"`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Choice::Auto),
            "avx2" => Ok(Choice::Avx2),
            "portable" => Ok(Choice::Portable),
            other => Err(DrillError::invalid(
                "kernel",
                format!("{CHOICES}, got {other:?}"),
            )),
        }
    }
}

impl Choice {
    /// the kernel of this choice on this CPU; `avx2` on a CPU without it is an error.
    pub fn kernel(self) -> Result<Kernel> {
        match self {
            Choice::Auto => Ok(Kernel::detect()),
            Choice::Portable => Ok(Kernel::Portable),
            Choice::Avx2 if Kernel::Avx2.available() => Ok(Kernel::Avx2),
            Choice::Avx2 => Err(DrillError::invalid(
                "kernel",
                "\"avx2\": this CPU lacks AVX2 or FMA",
            )),
        }
    }
}

/// the name of the environment variable read by [`active`].
pub const ENV: &str = "DRILLOPT_KERNEL";

/// the process-wide choice: none yet (follow [`ENV`]), auto or portable.
static FORCED: AtomicU8 = AtomicU8::new(0);

/// sets the kernel of the runs started from now on, for the whole process (over [`ENV`]);
/// an error (and no change) for `avx2` on a CPU without it.
pub fn force(choice: Choice) -> Result<()> {
    choice.kernel()?;
    let code = match choice {
        Choice::Auto => 1,
        Choice::Portable => 2,
        Choice::Avx2 => 3,
    };
    FORCED.store(code, Ordering::Relaxed);
    Ok(())
}

/// the kernel a run started now uses; an invalid [`ENV`] is an error.
pub fn active() -> Result<Kernel> {
    let choice = match FORCED.load(Ordering::Relaxed) {
        1 => Choice::Auto,
        2 => Choice::Portable,
        3 => Choice::Avx2,
        _ => match std::env::var(ENV) {
            Err(_) => Choice::Auto,
            Ok(v) => v
                .parse::<Choice>()
                .map_err(|_| DrillError::invalid(ENV, format!("{CHOICES}, got {v:?}")))?,
        },
    };
    choice
        .kernel()
        .map_err(|e| DrillError::invalid(ENV, e.to_string()))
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
        // SAFETY: `Kernel::Avx2` is only ever chosen when the CPU has AVX2 and FMA
        // (Kernel::detect, Choice::kernel).
        Kernel::Avx2 => unsafe { run_avx2(task) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Kernel::Avx512` is only ever chosen when the CPU has it (Kernel::detect).
        Kernel::Avx512 => unsafe { run_avx512(task) },
        _ => task.run(Kernel::Portable),
    }
}

// the time loop is compiled without `fma`: its lane arithmetic must stay unfused (the same
// bits as the portable loop); the block loop and the norm kernel enable it for themselves
// (`blocks::advance`, `forms::RowGroups::fused_dots`). a `mul_add` compiled here would be a
// call to libm's `fma`: the norm kernel's were 58 % of a 91-mode realization on an AVX2 CPU,
// while `avx512f`, which implies `fma`, hid it. (rustc never fuses `a * b + c` by itself, so
// the implied `fma` does not change the time loop's bits.)
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<T: Task>(task: T) -> T::Output {
    task.run(Kernel::Avx2)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
unsafe fn run_avx512<T: Task>(task: T) -> T::Output {
    task.run(Kernel::Avx512)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_parse_and_bad_names_are_invalid_parameters() {
        assert_eq!("auto".parse::<Choice>().unwrap(), Choice::Auto);
        assert_eq!("portable".parse::<Choice>().unwrap(), Choice::Portable);
        assert_eq!("avx2".parse::<Choice>().unwrap(), Choice::Avx2);
        assert!(matches!(
            "avx512".parse::<Choice>(),
            Err(DrillError::InvalidParameter { .. })
        ));
        assert_eq!(Kernel::Portable.name(), "portable");
        assert!(Kernel::Portable.available() && Kernel::detect().available());
    }
}
