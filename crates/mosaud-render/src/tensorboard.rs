//! A TensorBoard image event as the bytes of one TFRecord, to append to an event file: an
//! `Event { wall_time, step, summary { value { tag, image { height, width, colorspace,
//! encoded_image_string } } } }`. With an animated GIF as the encoded image, TensorBoard's
//! image dashboard plays the video (what tensorboardX's `add_video` writes).
//!
//! The protobuf fields are written by hand (five messages, a dozen fields) and the record is
//! framed as TFRecord: length, masked CRC-32C of the length, data, masked CRC-32C of the data.

use std::sync::OnceLock;

/// CRC-32C (Castagnoli), as TFRecord uses.
pub fn crc32c(data: &[u8]) -> u32 {
    static TABLE: OnceLock<[u32; 256]> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        std::array::from_fn(|i| (0..8).fold(i as u32, |c, _| if c & 1 == 1 { (c >> 1) ^ 0x82f6_3b78 } else { c >> 1 }))
    });
    !data.iter().fold(!0u32, |c, &b| table[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8))
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// Field `field` with wire type 0 (varint).
fn put_varint(out: &mut Vec<u8>, field: u32, v: u64) {
    varint(out, u64::from(field << 3));
    varint(out, v);
}

/// Field `field` with wire type 2 (length-delimited bytes or a message).
fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    varint(out, u64::from(field << 3 | 2));
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// The serialised `Event` holding one image summary (RGB colour space).
pub fn image_event(tag: &str, step: i64, wall_time: f64, width: u32, height: u32, encoded: &[u8]) -> Vec<u8> {
    let mut image = Vec::with_capacity(encoded.len() + 16);
    put_varint(&mut image, 1, u64::from(height));
    put_varint(&mut image, 2, u64::from(width));
    put_varint(&mut image, 3, 3);
    put_bytes(&mut image, 4, encoded);
    let mut value = Vec::with_capacity(image.len() + tag.len() + 8);
    put_bytes(&mut value, 1, tag.as_bytes());
    put_bytes(&mut value, 4, &image);
    let mut summary = Vec::with_capacity(value.len() + 8);
    put_bytes(&mut summary, 1, &value);
    let mut event = Vec::with_capacity(summary.len() + 24);
    varint(&mut event, 1 << 3 | 1);
    event.extend_from_slice(&wall_time.to_le_bytes());
    put_varint(&mut event, 2, step as u64);
    put_bytes(&mut event, 5, &summary);
    event
}

/// `data` framed as one TFRecord.
pub fn tf_record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

/// [`image_event`] as a TFRecord, stamped with the current wall time.
pub fn image_record(tag: &str, step: i64, width: u32, height: u32, encoded: &[u8]) -> Vec<u8> {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    tf_record(&image_event(tag, step, now, width, height, encoded))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksums_and_layout() {
        // The CRC-32C check value, and the masked CRC of the 8-byte length 24 that the
        // TensorFlow writer puts in front of its first record (syntaxdot-summary's test bytes).
        assert_eq!(crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(masked_crc(&24u64.to_le_bytes()).to_le_bytes(), [163, 127, 75, 34]);
        let e = image_event("video", 300, 1.5, 4, 2, b"GIF89a");
        assert_eq!(e[0], 0x09);
        assert_eq!(&e[1..9], &1.5f64.to_le_bytes());
        assert_eq!(&e[9..12], &[0x10, 0xac, 0x02]);
        assert_eq!(e[12], 0x2a);
        assert!(e.windows(6).any(|w| w == b"GIF89a") && e.windows(5).any(|w| w == b"video"));
        let r = tf_record(&e);
        assert_eq!(u64::from_le_bytes(r[..8].try_into().unwrap()), e.len() as u64);
        assert_eq!(&r[12..12 + e.len()], e.as_slice());
        assert_eq!(r.len(), e.len() + 16);
    }
}
