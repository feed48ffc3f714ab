//! Compact text for u8 images: base64url (RFC 4648 §5, no padding), used by the explorer's URL
//! hash and by the bundled sample files, so a 28x28 digit is 1,046 characters and decodes to
//! exactly the pixels that were encoded.

use crate::error::FormatError;

const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

/// base64url without padding.
pub fn encode_base64url(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..=chunk.len() {
            out.push(char::from(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize]));
        }
    }
    out
}

/// Decodes base64url without padding; `max_bytes` bounds the output before anything is
/// allocated (the text is untrusted: a URL, a file).
pub fn decode_base64url(text: &str, max_bytes: usize) -> Result<Vec<u8>, FormatError> {
    let invalid = |found: String| FormatError::Invalid {
        path: "base64url".into(),
        expected: "base64url text (A-Z a-z 0-9 - _, no padding)".into(),
        found,
    };
    let len = text.len();
    if len % 4 == 1 {
        return Err(invalid(format!("{len} characters (a length of 4k+1)")));
    }
    let n_bytes = len / 4 * 3 + (len % 4).saturating_sub(1);
    if n_bytes > max_bytes {
        return Err(FormatError::Invalid {
            path: "base64url".into(),
            expected: format!("at most {max_bytes} bytes"),
            found: format!("{n_bytes} bytes"),
        });
    }
    let value = |c: u8| -> Result<u32, FormatError> {
        match c {
            b'A'..=b'Z' => Ok(u32::from(c - b'A')),
            b'a'..=b'z' => Ok(u32::from(c - b'a') + 26),
            b'0'..=b'9' => Ok(u32::from(c - b'0') + 52),
            b'-' => Ok(62),
            b'_' => Ok(63),
            _ => Err(invalid(format!("the character {:?}", char::from(c)))),
        }
    };
    let mut out = Vec::with_capacity(n_bytes);
    for chunk in text.as_bytes().chunks(4) {
        let mut n = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            n |= value(c)? << (18 - 6 * k);
        }
        for k in 0..chunk.len() - 1 {
            out.push((n >> (16 - 8 * k)) as u8);
        }
    }
    Ok(out)
}

/// Pixel values in `[black, white]` as u8 levels (rounded; out-of-range values clamp).
pub fn to_u8_levels(values: &[f32], black: f32, white: f32) -> Vec<u8> {
    let span = white - black;
    values
        .iter()
        .map(|&v| (((v - black) / span) * 255.0).round().clamp(0.0, 255.0) as u8)
        .collect()
}

/// u8 levels back to values in `[black, white]` (level / 255, as MNIST's pixels).
pub fn from_u8_levels(levels: &[u8], black: f32, white: f32) -> Vec<f32> {
    levels
        .iter()
        .map(|&l| black + f32::from(l) / 255.0 * (white - black))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc_4648_vectors() {
        // RFC 4648 §10, without padding.
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg"),
            ("fo", "Zm8"),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg"),
            ("fooba", "Zm9vYmE"),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(encode_base64url(plain.as_bytes()), coded);
            assert_eq!(decode_base64url(coded, 100).unwrap(), plain.as_bytes());
        }
        // The url-safe characters: 0xfb 0xff -> "-_8".
        assert_eq!(encode_base64url(&[0xfb, 0xff]), "-_8");
        assert_eq!(decode_base64url("-_8", 2).unwrap(), vec![0xfb, 0xff]);
    }

    #[test]
    fn bad_text_is_refused_with_a_reason() {
        assert!(decode_base64url("Zm9v!", 10)
            .unwrap_err()
            .to_string()
            .contains("4k+1"));
        assert!(decode_base64url("Zm+v", 10)
            .unwrap_err()
            .to_string()
            .contains("'+'"));
        assert!(decode_base64url("Zm9vYmFy", 5)
            .unwrap_err()
            .to_string()
            .contains("at most 5 bytes"));
    }

    #[test]
    fn levels_round_trip_exactly() {
        let levels: Vec<u8> = (0..=255).collect();
        let values = from_u8_levels(&levels, 0.0, 1.0);
        assert_eq!(values[255], 1.0);
        assert_eq!(to_u8_levels(&values, 0.0, 1.0), levels);
        assert_eq!(to_u8_levels(&[-0.5, 0.5, 7.0], 0.0, 1.0), vec![0, 128, 255]);
    }
}
