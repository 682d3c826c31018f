//! Interning canonical literal texts to ids as `reasoner/interning.py`'s `LiteralTable` does:
//! a literal and its complement are ids 2k and 2k+1 (the positive one even), numbered in the
//! order their first sign is met. Only the positive text is stored (the negative is `-` + it),
//! in one byte arena; the hash table holds 32-bit hashes and pair numbers, no per-literal
//! allocation (~30 bytes a pair).

/// FxHash's multiplier, shared with `ground.rs`'s key hasher.
pub(crate) const FX_K: u64 = 0x517c_c1b7_2722_0a95;

/// FxHash's step over a byte string from state `h`, 8 bytes (little-endian) a step, the tail
/// zero-padded: the mixing both this file's `hash` and `ground.rs`'s `KeyHasher` use.
#[inline]
pub(crate) fn mix_words(mut h: u64, bytes: &[u8]) -> u64 {
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let w = u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
        h = (h.rotate_left(5) ^ w).wrapping_mul(FX_K);
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let mut buf = [0u8; 8];
        buf[..rest.len()].copy_from_slice(rest);
        h = (h.rotate_left(5) ^ u64::from_le_bytes(buf)).wrapping_mul(FX_K);
    }
    h
}

/// A 64-bit hash of a byte string (FxHash-style, 8 bytes a step): speed over strength, the
/// texts are the user's own theory.
#[inline]
pub fn hash(bytes: &[u8]) -> u64 {
    let mut h = mix_words(bytes.len() as u64, bytes);
    // murmur3's finalizer: every input bit reaches the low bits the table indexes by (names
    // like `a1234567` differ in their last bytes, which a product alone leaves in the high bits)
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^ (h >> 33)
}

/// Ask for 2 MB pages under a large table (Linux `MADV_HUGEPAGE`; THP is often "madvise"
/// only): its probes are random, and with 4 KB pages each one past a few MB also misses the TLB.
/// Called before the first write, so the pages are made huge as they are first touched.
pub fn advise_huge_pages(v: &mut [u64]) {
    const HUGE: usize = 2 << 20;
    let start = v.as_mut_ptr() as usize;
    let end = start + std::mem::size_of_val(v);
    let (a, b) = ((start + HUGE - 1) & !(HUGE - 1), end & !(HUGE - 1));
    if b > a {
        // SAFETY: advice on whole pages inside the vector's own allocation; no memory changes
        unsafe {
            libc::madvise(a as *mut libc::c_void, b - a, libc::MADV_HUGEPAGE);
        }
    }
}

/// An open-addressing set of byte strings stored in an arena: `find_or_insert` gives each
/// distinct string its number in the order first seen.
pub struct StrSet {
    arena: Vec<u8>,
    ends: Vec<u32>, // ends[k]: end of string k in the arena (it starts at ends[k - 1] or 0)
    slots: Vec<u64>, // (hash >> 32 << 32) | (k + 1), at hash >> 32 & mask; 0 is empty
    mask: usize,
}

impl Default for StrSet {
    fn default() -> Self {
        Self::new()
    }
}

impl StrSet {
    pub fn new() -> StrSet {
        StrSet {
            arena: Vec::new(),
            ends: Vec::new(),
            slots: vec![0; 1024],
            mask: 1023,
        }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.ends.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    /// String k.
    #[inline]
    pub fn get(&self, k: usize) -> &[u8] {
        let start = if k == 0 { 0 } else { self.ends[k - 1] as usize };
        &self.arena[start..self.ends[k] as usize]
    }

    /// The number of `s`, numbering it if new: (number, new?). None past 4 GB of text.
    #[inline]
    pub fn find_or_insert(&mut self, s: &[u8]) -> Option<(u32, bool)> {
        self.find_or_insert_hashed(s, hash(s))
    }

    /// `find_or_insert` with `h = hash(s)` already computed.
    #[inline]
    pub fn find_or_insert_hashed(&mut self, s: &[u8], h: u64) -> Option<(u32, bool)> {
        let tag = (h >> 32) as u32;
        let mut at = (tag as usize) & self.mask;
        loop {
            let slot = self.slots[at];
            if slot == 0 {
                break;
            }
            if (slot >> 32) as u32 == tag {
                let k = (slot as u32 - 1) as usize;
                if self.get(k) == s {
                    return Some((k as u32, false));
                }
            }
            at = (at + 1) & self.mask;
        }
        let k = self.ends.len();
        if self.arena.len() + s.len() > u32::MAX as usize || k >= (u32::MAX / 2 - 1) as usize {
            return None;
        }
        self.arena.extend_from_slice(s);
        self.ends.push(self.arena.len() as u32);
        self.slots[at] = ((tag as u64) << 32) | (k as u64 + 1);
        if (k + 1) * 2 > self.slots.len() {
            self.grow();
        }
        Some((k as u32, true))
    }

    /// The number of `s` if present.
    pub fn find(&self, s: &[u8]) -> Option<u32> {
        let h = hash(s);
        let tag = (h >> 32) as u32;
        let mut at = (tag as usize) & self.mask;
        loop {
            let slot = self.slots[at];
            if slot == 0 {
                return None;
            }
            if (slot >> 32) as u32 == tag {
                let k = (slot as u32 - 1) as usize;
                if self.get(k) == s {
                    return Some(k as u32);
                }
            }
            at = (at + 1) & self.mask;
        }
    }

    /// Double the table. Positions come from the stored hash bits, so no text is hashed again,
    /// and the old slots are read in order: they land in the new table nearly in order too.
    fn grow(&mut self) {
        let n = self.slots.len() * 2;
        let mask = n - 1;
        let mut slots = vec![0u64; n];
        advise_huge_pages(&mut slots);
        for &slot in &self.slots {
            if slot != 0 {
                let mut at = ((slot >> 32) as usize) & mask;
                while slots[at] != 0 {
                    at = (at + 1) & mask;
                }
                slots[at] = slot;
            }
        }
        self.slots = slots;
        self.mask = mask;
    }

    /// Drop the hash table (lookups are over); the strings stay readable.
    pub fn freeze(&mut self) {
        self.slots = vec![0; 1];
        self.mask = 0;
        self.arena.shrink_to_fit();
        self.ends.shrink_to_fit();
    }
}

const RECENT: usize = 4096;

/// Literal texts <-> ids, complements paired, as `LiteralTable`.
///
/// A theory names most literals again within a few lines (a chain's body is the next line's
/// head); a small direct-mapped cache of recent texts answers those without touching the big
/// table, whose every probe is a cache miss past a few hundred thousand literals.
pub struct Literals {
    pub pos: StrSet,         // positive canonical texts, pair k = ids 2k, 2k+1
    recent: Vec<(u64, u32)>, // (hash, pair + 1) by hash % RECENT; 0: empty
}

impl Default for Literals {
    fn default() -> Self {
        Literals {
            pos: StrSet::new(),
            recent: vec![(0, 0); RECENT],
        }
    }
}

impl Literals {
    /// The id of a canonical literal text (`-` first for a negated one); None past 4 GB.
    #[inline]
    pub fn intern(&mut self, canon: &[u8]) -> Option<u32> {
        let (neg, pos) = match canon.first() {
            Some(b'-') => (1, &canon[1..]),
            _ => (0, canon),
        };
        let h = hash(pos);
        let slot = (h as usize) % RECENT;
        let (rh, rk) = self.recent[slot];
        if rk != 0 && rh == h && self.pos.get(rk as usize - 1) == pos {
            return Some(2 * (rk - 1) + neg);
        }
        let (k, _) = self.pos.find_or_insert_hashed(pos, h)?;
        self.recent[slot] = (h, k + 1);
        Some(2 * k + neg)
    }

    /// Number of literal ids (both signs).
    #[inline]
    pub fn n_ids(&self) -> usize {
        2 * self.pos.len()
    }

    /// The positive text of pair k.
    #[inline]
    pub fn positive(&self, k: usize) -> &[u8] {
        self.pos.get(k)
    }
}
