//! Tokens: 32 random bytes from the operating system, shown once, stored as their SHA-256 and
//! compared in constant time. An annotator's token and an invite name their row
//! (`ddt_a_<id>_<secret>`, `ddt_i_<id>_<secret>`) so a check is one lookup and one comparison;
//! the admin token is `ddt_admin_<secret>`.

use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use crate::error::ServiceError;

/// What a token is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenKind {
    /// The admin's.
    Admin,
    /// An annotator's.
    Annotator,
    /// An invite's.
    Invite,
}

impl TokenKind {
    fn prefix(self) -> &'static str {
        match self {
            Self::Admin => "ddt_admin_",
            Self::Annotator => "ddt_a_",
            Self::Invite => "ddt_i_",
        }
    }
}

/// A fresh secret: 32 random bytes, hex.
pub fn new_secret() -> Result<String, ServiceError> {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes)
        .map_err(|e| ServiceError::Stopped(format!("no randomness: {e}")))?;
    Ok(hex(&bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of `secret`, hex: what is stored.
pub fn hash_secret(secret: &str) -> String {
    hex(&Sha256::digest(secret.as_bytes()))
}

/// Whether `secret` hashes to `stored`, compared in constant time.
pub fn secret_matches(secret: &str, stored: &str) -> bool {
    hash_secret(secret)
        .as_bytes()
        .ct_eq(stored.as_bytes())
        .into()
}

/// The token of row `id` (None for the admin's) with `secret`.
pub fn token(kind: TokenKind, id: Option<i64>, secret: &str) -> String {
    match id {
        Some(id) => format!("{}{id}_{secret}", kind.prefix()),
        None => format!("{}{secret}", kind.prefix()),
    }
}

/// Splits a token of `kind` into its row id (for annotators and invites) and secret.
pub fn parse_token(kind: TokenKind, token: &str) -> Option<(Option<i64>, &str)> {
    let rest = token.strip_prefix(kind.prefix())?;
    if kind == TokenKind::Admin {
        return Some((None, rest));
    }
    let (id, secret) = rest.split_once('_')?;
    Some((Some(id.parse().ok()?), secret))
}

/// The bearer token of an `Authorization` header value.
pub fn bearer(header: Option<&str>) -> Result<&str, ServiceError> {
    let value = header.ok_or_else(|| {
        ServiceError::Unauthorized("no token: send the header 'Authorization: Bearer TOKEN'".into())
    })?;
    value.strip_prefix("Bearer ").map(str::trim).ok_or_else(|| {
        ServiceError::Unauthorized("the Authorization header is not 'Bearer TOKEN'".into())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_round_trip_and_only_their_secret_matches() {
        let s = new_secret().expect("randomness");
        assert_eq!(s.len(), 64);
        assert_ne!(s, new_secret().expect("randomness"));
        let t = token(TokenKind::Annotator, Some(7), &s);
        assert_eq!(
            parse_token(TokenKind::Annotator, &t),
            Some((Some(7), s.as_str()))
        );
        assert_eq!(parse_token(TokenKind::Invite, &t), None);
        let stored = hash_secret(&s);
        assert!(secret_matches(&s, &stored));
        assert!(!secret_matches(&format!("{s}0"), &stored));
        // sha256("abc"), FIPS 180-2's example.
        assert_eq!(
            hash_secret("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert!(bearer(None).is_err());
        assert!(bearer(Some("Basic x")).is_err());
        assert_eq!(bearer(Some("Bearer abc")).ok(), Some("abc"));
    }
}
