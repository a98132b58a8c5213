//! the bit-rock interaction (Section 2.4 and 3.2) and the bit solve of a time step.
//!
//! - [`law`]: the mean law, Eq. 17-18, and the random law, Eq. 31-35;
//! - [`newton`]: the Newton solve of the two bit velocities of a step, its first iteration
//!   prepared ahead (for one realization or a batch);
//! - [`fallback`]: the bracketed solve near stick.

pub mod fallback;
pub mod law;
pub mod newton;

pub use law::{BitForces, BitRock};
pub use newton::{AtGuess, BitSolver, Concluded, FirstIteration, Iterate, Solved};
