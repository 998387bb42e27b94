//! Serialisable random-stream states (checkpoints, exact resume).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The exact state of a ChaCha8 random stream (key, stream and word position), serialisable:
/// checkpoints store where an arena's stream stood when its episode began
/// ([`Env::episode_start`]) and the trainer's sampling and shuffling streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RngState {
    /// The 256-bit ChaCha key.
    pub key: [u8; 32],
    /// The ChaCha stream.
    pub stream: u64,
    /// Position in the stream in 32-bit words, as (high, low) 64-bit halves.
    pub word_pos: [u64; 2],
}

impl RngState {
    /// Captures the state of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let pos = rng.get_word_pos();
        Self {
            key: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: [(pos >> 64) as u64, pos as u64],
        }
    }

    /// A generator in exactly the captured state.
    pub fn to_rng(&self) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.key);
        rng.set_stream(self.stream);
        rng.set_word_pos(((self.word_pos[0] as u128) << 64) | self.word_pos[1] as u128);
        rng
    }
}
