//! reproducible random streams (SPEC 4): realization `j` of a study draws its germs from its
//! own stream of one study seed, so that results depend neither on the number of threads
//! nor on the chunking, and the same realizations serve every design point.

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::germ::sample_germ;
use super::random_matrices::Germs;
use crate::error::Result;
use crate::params::Params;

/// the substreams of one realization, one per germ.
const MASS: u32 = 0;
const DAMPING: u32 = 1;
const STIFFNESS: u32 = 2;
const BIT_ROCK: u32 = 3;

/// the generator of realization `j` of a study: `ChaCha8Rng::seed_from_u64(seed)` on stream
/// `j`, positioned at the start of substream `k` (one per germ: M, C, K, bit-rock), so that
/// changing one dispersion leaves the draws of the other germs unchanged.
pub fn realization_rng(seed: u64, realization: u64, substream: u32) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(realization);
    rng.set_word_pos(u128::from(substream) << 40);
    rng
}

/// the germs of realization `j` for a model of `n` modes and `rigid` rigid modes.
pub fn draw_germs(params: &Params, n: usize, rigid: usize, seed: u64, j: u64) -> Result<Germs> {
    let u = &params.uncertainty;
    let draw = |k: u32, p: usize, delta: f64| -> Result<Option<Vec<f64>>> {
        if delta == 0.0 {
            return Ok(None);
        }
        let mut rng = realization_rng(seed, j, k);
        sample_germ(p, delta, &mut rng).map(Some)
    };
    let bit = draw(BIT_ROCK, 2, u.bit_rock)?.map(|g| [[g[0], g[1]], [g[2], g[3]]]);
    Ok(Germs {
        mass: draw(MASS, n, u.mass)?,
        damping: draw(DAMPING, n, u.damping)?,
        stiffness: draw(STIFFNESS, n - rigid, u.stiffness)?,
        bit_rock: bit,
    })
}
