//! FNV-1a (64 bit): the one hash behind scene content hashes, chain-list hashes and state
//! hashes; and pyhash's FNV-1 (32 bit), which CALVIN seeds its evaluation resets with. Both
//! are the same on every run and machine, which is all they are for; neither is a
//! cryptographic hash.

/// An FNV-1a hasher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    const PRIME: u64 = 0x0100_0000_01b3;

    /// Adds bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        for x in b {
            self.0 ^= *x as u64;
            self.0 = self.0.wrapping_mul(Self::PRIME);
        }
        self
    }

    /// Adds each float's bit pattern (little-endian), so equal hashes mean bit-identical
    /// numbers.
    pub fn floats(&mut self, v: &[f32]) -> &mut Self {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
        self
    }

    /// Adds one part of a sequence of parts: its bytes, then a separator (0xff, which no
    /// UTF-8 text holds), so `["ab", "c"]` and `["a", "bc"]` differ.
    pub fn part(&mut self, b: &[u8]) -> &mut Self {
        self.bytes(b).bytes(&[0xff])
    }

    /// The hash.
    pub fn finish(&self) -> u64 {
        self.0
    }

    /// The hash as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// FNV-1a of one byte string.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    Fnv1a::default().bytes(bytes).finish()
}

/// pyhash's `fnv1_32` of a Python `str`, as CALVIN seeds its evaluation resets with it (spec
/// 6.5): FNV-1 (multiply, then XOR) over 32 bits, starting from 0 rather than FNV's offset
/// basis, over the string's UTF-16-LE bytes.
pub fn pyhash_fnv1_32(text: &str) -> u32 {
    let mut h: u32 = 0;
    for unit in text.encode_utf16() {
        for b in unit.to_le_bytes() {
            h = h.wrapping_mul(0x0100_0193) ^ u32::from(b);
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_pyhash_fnv1_32_of_a_str() {
        // pyhash's own test vector for the str "test" (its bytes b"test" give 3698262380).
        assert_eq!(pyhash_fnv1_32("test"), 3_910_690_890);
        // The spec's worked example: the first state of CALVIN's published list.
        assert_eq!(
            pyhash_fnv1_32(
                "dict_values([1, 1, 'left', 'open', 'slider_left', 'table', 'slider_right', 0])"
            ),
            2_138_410_836
        );
    }

    #[test]
    fn matches_the_published_fnv1a_test_vectors() {
        // From the FNV reference test suite.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn parts_are_separated() {
        let h = |parts: &[&[u8]]| {
            let mut f = Fnv1a::default();
            for p in parts {
                f.part(p);
            }
            f.hex()
        };
        assert_ne!(h(&[b"ab", b"c"]), h(&[b"a", b"bc"]));
    }
}
