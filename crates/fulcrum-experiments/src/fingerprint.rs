//! A short identity of what a run was made from (a sweep's `sweep_id`, a sharded test's `run`):
//! 16 hex digits of a SHA-256 over length-prefixed pieces, so that no two lists of pieces hash
//! alike by running into each other.

use sha2::{Digest, Sha256};

/// The hash being built.
#[derive(Default)]
pub(crate) struct Fingerprint(Sha256);

impl Fingerprint {
    /// Adds one piece (its length first).
    pub(crate) fn piece(&mut self, bytes: &[u8]) {
        self.0.update((bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
    }

    /// The first 8 bytes of the digest, as 16 lower-case hex digits.
    pub(crate) fn hex(self) -> String {
        self.0.finalize()[..8]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::Fingerprint;

    #[test]
    fn pieces_do_not_run_into_each_other() {
        let of = |pieces: &[&str]| {
            let mut f = Fingerprint::default();
            pieces.iter().for_each(|p| f.piece(p.as_bytes()));
            f.hex()
        };
        assert_eq!(of(&["ab", "c"]).len(), 16);
        assert_eq!(of(&["ab", "c"]), of(&["ab", "c"]));
        assert_ne!(of(&["ab", "c"]), of(&["a", "bc"]));
    }
}
