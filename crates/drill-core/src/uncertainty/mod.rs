//! the nonparametric probabilistic model of uncertainties (Section 3, SPEC 4).
//!
//! - [`germ`]: realizations of the SE⁺ germ `[G]`, Appendix A, and its dispersion, Eq. 29;
//! - [`random_matrices`]: the random reduced matrices, Eq. 27-28;
//! - [`streams`]: the random stream of each realization of a study.
//!
//! the random bit-rock law (Eq. 31-35) is in [`crate::bitrock::law`].

pub mod germ;
pub mod random_matrices;
pub mod streams;

pub use germ::{sample_germ, se_plus};
pub use random_matrices::{reduced_matrices, Germs};
pub use streams::{draw_germs, realization_rng};
