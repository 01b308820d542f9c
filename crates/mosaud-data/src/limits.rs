//! Size bounds of the reader: what a field's header may declare before anything is allocated
//! for it. A corrupt shape or length field (a flipped bit in a dimension, a huge declared chunk)
//! must give an error, not an allocation of gigabytes.
//!
//! Every field is checked against its *stored* bytes before it is decoded:
//!
//! - declared bytes = product of the shape × element size, computed without overflow;
//! - at most [`MAX_FIELD_BYTES`] per field;
//! - compact storage: declared ≤ the bytes in the object header;
//! - contiguous storage: declared ≤ the stored run, which must lie inside the file;
//! - chunked storage: every chunk inside the file, the allocated chunks covering the declared
//!   shape (no field of a kitchen file is left to fill values), and each chunk's decoded size
//!   at most its stored size (unfiltered) or [`MAX_INFLATE_RATIO`] × its stored size (filtered),
//!   so that the total is bounded by the file size;
//! - variable-length strings: at most one per declared element and at most the file's size of
//!   text in all.

/// Largest number of bytes one field may decode to: 1 GiB, about 28 times the observations of
/// the largest kitchen dataset (157,091 rows × 60 f32 = 37.7 MB).
pub const MAX_FIELD_BYTES: u64 = 1 << 30;

/// Largest decoded / stored ratio of a filtered chunk: deflate's (zlib's) maximum
/// compression ratio is 1032:1. Filters that can compress further (scale-offset of a constant
/// chunk) are refused by this bound; no kitchen file uses them.
pub const MAX_INFLATE_RATIO: u64 = 1032;
