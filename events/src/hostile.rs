//! Damaged copies of a file, for robustness tests (readers, graph and config loaders) and as
//! fuzzing seeds: cuts, bit flips, runs of random bytes and a scrambled head, all from a
//! seeded generator so a failing case can be named and rerun.

/// One damaged copy: what was done (e.g. `bit flip at 812`) and the bytes.
pub struct Damaged {
    pub what: String,
    pub bytes: Vec<u8>,
}

/// 57 damaged copies of `original`: 24 cuts spread over its length, 24 single bit flips, 8
/// runs of 16 random bytes and its first 64 bytes scrambled. The same seed gives the same
/// copies.
pub fn damaged_copies(original: &[u8], seed: u64) -> Vec<Damaged> {
    let mut state = seed | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let n = original.len().max(1);
    let mut out = Vec::with_capacity(57);
    for k in 0..24 {
        let at = (n * k / 24 + next() as usize % (n / 24 + 1)).min(n - 1);
        out.push(Damaged { what: format!("cut at {at}"), bytes: original[..at.min(original.len())].to_vec() });
    }
    for _ in 0..24 {
        let mut d = original.to_vec();
        let at = next() as usize % n;
        if let Some(b) = d.get_mut(at) {
            *b ^= 1 << (next() % 8);
        }
        out.push(Damaged { what: format!("bit flip at {at}"), bytes: d });
    }
    for _ in 0..8 {
        let mut d = original.to_vec();
        let at = next() as usize % n;
        for b in d.iter_mut().skip(at).take(16) {
            *b = next() as u8;
        }
        out.push(Damaged { what: format!("random bytes at {at}"), bytes: d });
    }
    let mut head = original.to_vec();
    for b in head.iter_mut().take(64) {
        *b = next() as u8;
    }
    out.push(Damaged { what: "scrambled head".into(), bytes: head });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_are_seeded_and_damaged() {
        let original: Vec<u8> = (0..=255u8).cycle().take(4096).collect();
        let (a, b) = (damaged_copies(&original, 7), damaged_copies(&original, 7));
        assert_eq!(a.len(), 57);
        assert!(a.iter().zip(&b).all(|(x, y)| x.what == y.what && x.bytes == y.bytes), "same seed, same copies");
        assert!(a.iter().all(|d| d.bytes != original), "every copy differs from the original");
        assert!(a[..24].iter().all(|d| d.bytes.len() < original.len()));
    }
}
