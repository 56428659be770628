//! FNV-1a 64 (Fowler, Noll, Vo): a stable hash of bytes, the same on every build and
//! host (unlike `std`'s `DefaultHasher`), for names that must agree across processes:
//! a scenario's digest in the roles' tokens, a venv's folder from its pins. A check
//! against mistakes, not a signature.

/// FNV-1a 64's offset basis and prime.
const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
const PRIME: u64 = 0x0000_0100_0000_01b3;

/// FNV-1a 64 of `bytes`.
pub fn fnv1a_64<'a>(bytes: impl IntoIterator<Item = &'a u8>) -> u64 {
    bytes.into_iter().fold(OFFSET_BASIS, |h, b| (h ^ u64::from(*b)).wrapping_mul(PRIME))
}

#[cfg(test)]
mod tests {
    /// The published test vectors (the empty string, "a", "foobar").
    #[test]
    fn fnv1a_64_gives_the_reference_values() {
        assert_eq!(super::fnv1a_64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(super::fnv1a_64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(super::fnv1a_64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
