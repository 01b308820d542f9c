//! Byte edits of a valid file, the mutations every reader's fuzz test starts from.
//!
//! An [`Edit`] is what a generator draws: a kind of edit and where, the position `P` in the
//! test's own terms (a fraction of the file, a place near a header) that the test resolves to
//! an index when the edit is applied, against the bytes as the earlier edits left them. What
//! an `Insert` inserts is of type `I` (random bytes, a text fragment).

/// One byte edit, drawn by a generator. `Debug` is the case's description in a failure and
/// its variant name the case's kind in a [`crate::Tally`] (see [`crate::variant`]).
#[derive(Debug, Clone)]
pub enum Edit<P, I> {
    /// Cut the bytes at `f / 2^32` of their length.
    Truncate(u32),
    /// Flip bit `bit` (0–7) of the byte at the position.
    Flip(P, u8),
    /// Overwrite the byte at the position.
    Byte(P, u8),
    /// Overwrite the 8 bytes from the position with this little-endian word, as far as the
    /// bytes reach.
    Word(P, u64),
    /// Delete this many bytes from the position, as far as the bytes reach.
    Delete(P, u16),
    /// Insert these bytes before the position.
    Insert(P, I),
}

impl<P, I: AsRef<[u8]>> Edit<P, I> {
    /// Applies the edit to `b`, which must not be empty; `at` resolves a position to an index
    /// below its second argument, the current length of `b`.
    pub fn apply(&self, b: &mut Vec<u8>, at: impl Fn(&P, usize) -> usize) {
        let len = b.len();
        match self {
            Edit::Truncate(f) => b.truncate(((*f as u64 * len as u64) >> 32) as usize),
            Edit::Flip(p, bit) => b[at(p, len)] ^= 1 << bit,
            Edit::Byte(p, value) => b[at(p, len)] = *value,
            Edit::Word(p, word) => {
                let i = at(p, len);
                for (k, v) in word.to_le_bytes().into_iter().enumerate() {
                    if let Some(x) = b.get_mut(i + k) {
                        *x = v;
                    }
                }
            }
            Edit::Delete(p, n) => {
                let i = at(p, len);
                b.drain(i..(i + *n as usize).min(len));
            }
            Edit::Insert(p, bytes) => {
                let i = at(p, len);
                b.splice(i..i, bytes.as_ref().iter().copied());
            }
        }
    }
}

/// The index at `f / 2^32` of `len`: a position drawn as a fraction of the file.
pub fn fraction(f: u32, len: usize) -> usize {
    ((f as u64 * len as u64) >> 32) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    type E = Edit<usize, &'static str>;

    fn edited(e: E) -> Vec<u8> {
        let mut b = b"0123456789".to_vec();
        e.apply(&mut b, |&i, len| i.min(len - 1));
        b
    }

    #[test]
    fn each_edit_changes_the_bytes_at_its_index() {
        assert_eq!(edited(E::Truncate(1 << 31)), b"01234");
        assert_eq!(edited(E::Flip(0, 0)), b"1123456789");
        assert_eq!(edited(E::Byte(9, b'x')), b"012345678x");
        assert_eq!(edited(E::Word(6, u64::from_le_bytes(*b"abcdefgh"))), b"012345abcd");
        assert_eq!(edited(E::Delete(8, 40)), b"01234567");
        assert_eq!(edited(E::Insert(2, "ab")), b"01ab23456789");
    }

    #[test]
    fn a_fraction_stays_below_the_length() {
        assert_eq!(fraction(0, 100), 0);
        assert_eq!(fraction(1 << 31, 100), 50);
        assert_eq!(fraction(u32::MAX, 100), 99);
    }
}
