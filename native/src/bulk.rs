//! The bulk path of `kbs reason FILES --json`: theory files read, scanned, interned, reasoned on
//! and written as JSON without a Python object per rule.
//!
//! Every step is the Python path's, so the output is its output byte for byte (timings aside):
//! lines by `scan.rs` (the fast-path grammar), literals numbered in the order `Theory.__init__`
//! interns them (`intern.rs`), superiority pairs as `Theory` keeps them (sorted, complementary
//! heads only), `engine::infer`, then the object of `Result.to_json` as `Result.write_json`
//! writes it. Whenever this path cannot be sure of that (a line the fast grammar rejects, a byte
//! that is not printable ASCII, a duplicate label, a superiority naming an unknown label or on a
//! cycle, ...), `load` returns the reason and the Python path runs, with its diagnostics.

use std::collections::HashMap;
use std::fs::File;
use std::io::{self, Read, Write};
use std::time::Instant;

use crate::engine;
use crate::intern::{hash, Literals, StrSet};
use crate::scan::{self, Line, DEFEATER, STRICT};

/// A theory read by the bulk path, then its conclusions.
pub struct Bulk {
    lits: Literals,
    heads: Vec<u32>,
    kinds: Vec<u8>,
    body_ends: Vec<u32>, // rule r's body is body_items[body_ends[r - 1]..body_ends[r]]
    body_items: Vec<u32>,
    sup: Vec<(u32, u32)>,
    /// rules as written (`Theory.rule_count`)
    pub rule_count: usize,
    /// rules that can conclude a motion primitive (`Theory.primitive_rules`)
    pub primitive_rules: usize,
    pub parse_ms: f64,
    pub ground_ms: f64,
    pub infer_ms: f64,
    pub facts: usize,
    pub ground_rules: usize,
    pub rounds: u32,
    big_d: Vec<u8>,
    d: Vec<u8>,
    reasoned: bool,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Byte strings one after another.
#[derive(Default)]
struct Arena {
    text: Vec<u8>,
    ends: Vec<u32>,
}

impl Arena {
    fn push(&mut self, t: &[u8]) -> Option<()> {
        if self.text.len() + t.len() > u32::MAX as usize {
            return None;
        }
        self.text.extend_from_slice(t);
        self.ends.push(self.text.len() as u32);
        Some(())
    }

    fn len(&self) -> usize {
        self.ends.len()
    }

    fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    fn get(&self, k: usize) -> &[u8] {
        let s = if k == 0 { 0 } else { self.ends[k - 1] as usize };
        &self.text[s..self.ends[k] as usize]
    }
}

/// Sort keys by their high 32 bits (LSD radix, 4 passes of 8 bits), linear in their number.
fn radix_sort_high32(keys: &mut Vec<u64>) {
    let mut tmp = vec![0u64; keys.len()];
    for pass in 0..4 {
        let shift = 32 + 8 * pass;
        let mut count = [0usize; 257];
        for &k in keys.iter() {
            count[((k >> shift) & 0xff) as usize + 1] += 1;
        }
        for i in 0..256 {
            count[i + 1] += count[i];
        }
        for &k in keys.iter() {
            let b = ((k >> shift) & 0xff) as usize;
            tmp[count[b]] = k;
            count[b] += 1;
        }
        std::mem::swap(keys, &mut tmp);
    }
}

/// Read and check theory files; the reason when the Python path must read them instead.
pub fn load(paths: &[String]) -> Result<Bulk, String> {
    load_chunked(paths, CHUNK)
}

/// Bytes read at a time: a piece of a file stays in cache while it is scanned, and a file of
/// 300 MB is never held whole.
pub const CHUNK: usize = 256 << 10;

/// `load`, reading `chunk` bytes at a time (more when a line is longer); tests use tiny ones.
pub fn load_chunked(paths: &[String], chunk: usize) -> Result<Bulk, String> {
    let t0 = Instant::now();
    let mut lits = Literals::default();
    let mut heads: Vec<u32> = Vec::new();
    let mut kinds: Vec<u8> = Vec::new();
    let mut body_ends: Vec<u32> = Vec::new();
    let mut body_items: Vec<u32> = Vec::new();
    // labels as written (an arena), each with its rule and (hash << 32 | label number): the
    // duplicate check sorts those keys instead of probing a table per rule (a cache miss each)
    let mut labels = Arena::default();
    let mut label_rule: Vec<u32> = Vec::new();
    let mut label_keys: Vec<u64> = Vec::new();
    let mut sup_names = Arena::default(); // a, b of every `a > b`, in order
    let mut primitive_rules = 0usize;
    let mut body: Vec<scan::Span> = Vec::new();
    let mut scratch: Vec<u8> = Vec::new();
    let too_big = || "more literals or text than 32-bit ids hold".to_string();
    let mut buf: Vec<u8> = vec![0; chunk.max(1)];
    for name in paths {
        let mut file = File::open(name).map_err(|e| format!("cannot read '{name}': {e}"))?;
        let split_error = |e: scan::SplitError| {
            match e {
            scan::SplitError::Byte(line, b) => format!(
                "{name}:{line}: byte 0x{b:02x} (not printable ASCII: Python's \\w and \\s are Unicode)"
            ),
            scan::SplitError::LoneCr(line) => {
                format!("{name}:{line}: a carriage return not before a line feed")
            }
        }
        };
        let mut on_line = |lineno: usize, line: &[u8], has_q: bool| -> Result<(), String> {
            match scan::scan_line(line, has_q, &mut body) {
                Line::Blank => {}
                Line::Reject => {
                    return Err(format!(
                    "{name}:{lineno}: not a line of the fast grammar (the Python scanner reads it)"
                ))
                }
                Line::Sup((a0, a1), (b0, b1)) => {
                    sup_names.push(&line[a0..a1]).ok_or_else(too_big)?;
                    sup_names.push(&line[b0..b1]).ok_or_else(too_big)?;
                }
                Line::Rule { label, kind, head } => {
                    let r = heads.len() as u32;
                    if let Some((s, e)) = label {
                        let t = &line[s..e];
                        label_keys.push((hash(t) >> 32) << 32 | labels.len() as u64);
                        labels.push(t).ok_or_else(too_big)?;
                        label_rule.push(r);
                    }
                    let h = canon_of(line, head, &mut scratch);
                    if kind != DEFEATER && h.starts_with(b"P_") {
                        primitive_rules += 1;
                    }
                    heads.push(lits.intern(h).ok_or_else(too_big)?);
                    kinds.push(kind);
                    for &sp in body.iter() {
                        let b = canon_of(line, sp, &mut scratch);
                        body_items.push(lits.intern(b).ok_or_else(too_big)?);
                    }
                    body_ends.push(body_items.len() as u32);
                    if heads.len() >= u32::MAX as usize / 2 || body_items.len() >= u32::MAX as usize
                    {
                        return Err(too_big());
                    }
                }
            }
            Ok(())
        };
        let (mut filled, mut lineno) = (0usize, 1usize);
        loop {
            if filled == buf.len() {
                buf.resize(2 * buf.len(), 0); // a line longer than the buffer
            }
            let got = file
                .read(&mut buf[filled..])
                .map_err(|e| format!("cannot read '{name}': {e}"))?;
            filled += got;
            let eof = got == 0;
            // whole lines only, the rest carried to the next read (at the end: all of it)
            let upto = if eof {
                filled
            } else {
                match buf[..filled].iter().rposition(|&b| b == b'\n') {
                    Some(p) => p + 1,
                    None => continue,
                }
            };
            lineno = scan::for_each_line(&buf[..upto], lineno, &mut on_line, split_error)?;
            buf.copy_within(upto..filled, 0);
            filled -= upto;
            if eof {
                break;
            }
        }
    }
    // labels: no duplicate (Python renames one, with a warning)
    radix_sort_high32(&mut label_keys);
    let mut i = 0;
    while i < label_keys.len() {
        let mut j = i + 1;
        while j < label_keys.len() && label_keys[j] >> 32 == label_keys[i] >> 32 {
            j += 1;
        }
        // a run of one hash (two labels share 32 bits about once in 4e9 pairs): compare texts
        let run = &label_keys[i..j];
        for (a, &x) in run.iter().enumerate() {
            let x = labels.get(x as u32 as usize);
            if run[a + 1..]
                .iter()
                .any(|&y| labels.get(y as u32 as usize) == x)
            {
                return Err(format!(
                    "duplicate label '{}' (Python renames it, with a warning)",
                    String::from_utf8_lossy(x)
                ));
            }
        }
        i = j;
    }
    drop(label_keys);
    // superiority: every label known, no cycle; pairs of rules as a sorted set (Theory's
    // sup_origin_pairs), complementary heads only
    let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(sup_names.len() / 2);
    if !sup_names.is_empty() {
        let mut by_name = StrSet::new();
        for k in 0..labels.len() {
            by_name.find_or_insert(labels.get(k)).ok_or_else(too_big)?;
        }
        for j in (0..sup_names.len()).step_by(2) {
            let mut rk = [0u32; 2];
            for (slot, t) in rk.iter_mut().zip([sup_names.get(j), sup_names.get(j + 1)]) {
                match by_name.find(t) {
                    Some(k) => *slot = label_rule[k as usize],
                    None => {
                        return Err(format!(
                            "superiority names an unknown label '{}' (Python reports it)",
                            String::from_utf8_lossy(t)
                        ))
                    }
                }
            }
            pairs.push((rk[0], rk[1]));
        }
    }
    drop(labels);
    drop(label_rule);
    drop(sup_names);
    if has_cycle(&pairs, heads.len()) {
        return Err("the superiority relation has a cycle (Python warns)".to_string());
    }
    pairs.sort_unstable();
    pairs.dedup();
    pairs.retain(|&(w, lo)| heads[w as usize] == heads[lo as usize] ^ 1);
    pairs.shrink_to_fit();
    let rule_count = heads.len();
    Ok(Bulk {
        lits,
        heads,
        kinds,
        body_ends,
        body_items,
        sup: pairs,
        rule_count,
        primitive_rules,
        parse_ms: ms(t0),
        ground_ms: 0.0,
        infer_ms: 0.0,
        facts: 0,
        ground_rules: 0,
        rounds: 0,
        big_d: Vec::new(),
        d: Vec::new(),
        reasoned: false,
    })
}

#[inline]
fn canon_of<'a>(line: &'a [u8], (s, e): scan::Span, scratch: &'a mut Vec<u8>) -> &'a [u8] {
    scan::canon(&line[s..e], scratch)
}

/// Sort (key, index) pairs by key: LSD radix on the key's 8 bytes, a pass skipped where every
/// key has the same byte (the leading letters of most names); linear, where a comparison sort
/// of 1e7 texts took ~1 s.
fn radix_sort_by_key(v: &mut Vec<(u64, u32)>) {
    let mut tmp = vec![(0u64, 0u32); v.len()];
    for pass in 0..8 {
        let shift = 8 * pass;
        let mut count = [0usize; 257];
        for &(k, _) in v.iter() {
            count[((k >> shift) & 0xff) as usize + 1] += 1;
        }
        if count.contains(&v.len()) {
            continue;
        }
        for b in 0..256 {
            count[b + 1] += count[b];
        }
        for &e in v.iter() {
            let b = ((e.0 >> shift) & 0xff) as usize;
            tmp[count[b]] = e;
            count[b] += 1;
        }
        std::mem::swap(v, &mut tmp);
    }
}

/// Whether the rule graph of `a > b` pairs has a cycle (a self-loop included). Only a rule both
/// above and below another can be on one; when none is (the usual case) nothing is searched.
fn has_cycle(pairs: &[(u32, u32)], n_rules: usize) -> bool {
    if pairs.is_empty() {
        return false;
    }
    let mut above = vec![false; n_rules];
    for &(w, _) in pairs {
        above[w as usize] = true;
    }
    if !pairs.iter().any(|&(_, lo)| above[lo as usize]) {
        return false;
    }
    // Kahn's algorithm on the rules the pairs name
    let mut index: HashMap<u32, usize> = HashMap::new();
    for &(w, lo) in pairs {
        let n = index.len();
        index.entry(w).or_insert(n);
        let n = index.len();
        index.entry(lo).or_insert(n);
    }
    let n = index.len();
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut indeg = vec![0usize; n];
    for &(w, lo) in pairs {
        let (a, b) = (index[&w], index[&lo]);
        out[a].push(b);
        indeg[b] += 1;
    }
    let mut stack: Vec<usize> = (0..n).filter(|&v| indeg[v] == 0).collect();
    let mut seen = 0;
    while let Some(v) = stack.pop() {
        seen += 1;
        for &u in &out[v] {
            indeg[u] -= 1;
            if indeg[u] == 0 {
                stack.push(u);
            }
        }
    }
    seen < n
}

impl Bulk {
    /// Add the facts (canonical texts, distinct, in order) as rules of `fact_kind`, as
    /// `Theory.reason` does, and tag every literal. Once only.
    pub fn reason(
        &mut self,
        facts: &[String],
        v: engine::Variant,
        fact_kind: u8,
    ) -> Result<(), String> {
        if self.reasoned {
            return Err("a bulk theory is reasoned on once".to_string());
        }
        self.reasoned = true;
        let t0 = Instant::now();
        for f in facts {
            let t = f.as_bytes();
            let pos = t.strip_prefix(b"-").unwrap_or(t);
            if pos.first().is_none_or(|&b| b <= b'-') {
                // the output order puts every negated literal first: true of every name
                return Err(format!("a fact text this path does not order: {f:?}"));
            }
            let id = self
                .lits
                .intern(t)
                .ok_or_else(|| "too many literals".to_string())?;
            self.heads.push(id);
            self.kinds.push(fact_kind);
            self.body_ends.push(self.body_items.len() as u32);
        }
        self.facts = facts.len();
        self.lits.pos.freeze();
        let n_rules = self.heads.len();
        self.ground_rules = n_rules;
        let mut bodies: Vec<Vec<u32>> = Vec::with_capacity(n_rules);
        let mut start = 0usize;
        for &end in &self.body_ends {
            bodies.push(self.body_items[start..end as usize].to_vec());
            start = end as usize;
        }
        self.body_ends = Vec::new();
        self.body_items = Vec::new();
        self.ground_ms = ms(t0);
        let t1 = Instant::now();
        let g = engine::Ground {
            n_lits: self.lits.n_ids(),
            heads: &self.heads,
            kinds: &self.kinds,
            bodies: &bodies,
            sup_pairs: &self.sup,
            strict: STRICT,
            defeater: DEFEATER,
        };
        let c = engine::infer(&g, v);
        self.infer_ms = ms(t1);
        drop(bodies);
        self.heads = Vec::new();
        self.kinds = Vec::new();
        self.sup = Vec::new();
        self.big_d = c.big_d;
        self.d = c.d;
        self.rounds = c.rounds;
        Ok(())
    }

    /// How many literals are tagged +d and -d.
    pub fn counts(&self) -> (usize, usize) {
        let plus = self.d.iter().filter(|&&x| x == engine::PLUS).count();
        let minus = self.d.iter().filter(|&&x| x == engine::MINUS).count();
        (plus, minus)
    }

    /// Number of literal ids (`Result.literal_ids()`: every literal of a rule and its complement).
    pub fn literals(&self) -> usize {
        self.lits.n_ids()
    }

    /// Write the `kbs reason --json` object as `Result.write_json` writes `Result.to_json()`.
    pub fn write_json<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let n_pairs = self.lits.pos.len();
        let pos = &self.lits.pos;
        // positive texts in code point order (= UTF-8 byte order); every negated text sorts
        // before every positive one ('-' is below any first byte of a name), in the same order
        let mut keys: Vec<(u64, u32)> = (0..n_pairs)
            .map(|k| {
                let t = pos.get(k);
                let mut b = [0u8; 8];
                let m = t.len().min(8);
                b[..m].copy_from_slice(&t[..m]);
                (u64::from_be_bytes(b), k as u32)
            })
            .collect();
        radix_sort_by_key(&mut keys);
        // texts sharing their first 8 bytes: in the order of the rest
        let mut i = 0;
        while i < keys.len() {
            let mut j = i + 1;
            while j < keys.len() && keys[j].0 == keys[i].0 {
                j += 1;
            }
            if j - i > 1 {
                keys[i..j]
                    .sort_unstable_by(|x, y| pos.get(x.1 as usize).cmp(pos.get(y.1 as usize)));
            }
            i = j;
        }
        // texts and tags in that order, so every pass below reads memory in sequence
        let total: usize = (0..n_pairs).map(|k| pos.get(k).len()).sum();
        let mut text = Vec::with_capacity(total);
        let mut ends: Vec<u32> = Vec::with_capacity(n_pairs);
        // a pair's four tags in one byte, in pair order first (two arrays read in sequence), so
        // the gather in sorted order below reads one random byte a pair instead of four
        let packed: Vec<u8> = (0..n_pairs)
            .map(|k| {
                let (p, q) = (2 * k, 2 * k + 1);
                self.big_d[p] | self.big_d[q] << 2 | self.d[p] << 4 | self.d[q] << 6
            })
            .collect();
        let mut tags: Vec<u8> = Vec::with_capacity(n_pairs);
        for &(_, k) in &keys {
            let k = k as usize;
            text.extend_from_slice(pos.get(k));
            ends.push(text.len() as u32);
            tags.push(packed[k]);
        }
        drop(packed);
        drop(keys);
        let sorted = Sorted { text, ends, tags };
        w.write_all(b"{")?;
        // (key, shift of the positive literal's tag, value)
        let lists: [(&str, u32, u8); 4] = [
            ("+D", 0, engine::PLUS),
            ("-D", 0, engine::MINUS),
            ("+d", 4, engine::PLUS),
            ("-d", 4, engine::MINUS),
        ];
        for (n, &(key, shift, val)) in lists.iter().enumerate() {
            if n > 0 {
                w.write_all(b", ")?;
            }
            write!(w, "\"{key}\": [")?;
            let mut first = true;
            for neg in [true, false] {
                let sh = shift + if neg { 2 } else { 0 };
                for j in 0..n_pairs {
                    if (sorted.tags[j] >> sh) & 3 == val {
                        if !first {
                            w.write_all(b", ")?;
                        }
                        first = false;
                        w.write_all(b"\"")?;
                        if neg {
                            w.write_all(b"-")?;
                        }
                        write_escaped(w, sorted.get(j))?;
                        w.write_all(b"\"")?;
                    }
                }
            }
            w.write_all(b"]")?;
        }
        for (key, prefix) in [("perform", b"P_"), ("query", b"Q_")] {
            write!(w, ", \"{key}\": [")?;
            let mut first = true;
            for j in 0..n_pairs {
                let t = sorted.get(j);
                if (sorted.tags[j] >> 4) & 3 == engine::PLUS && t.starts_with(prefix) {
                    if !first {
                        w.write_all(b", ")?;
                    }
                    first = false;
                    w.write_all(b"\"")?;
                    write_escaped(w, &t[2..])?;
                    w.write_all(b"\"")?;
                }
            }
            w.write_all(b"]")?;
        }
        writeln!(
            w,
            ", \"stats\": {{\"rules\": {}, \"ground_rules\": {}, \"facts\": {}, \"literals\": {}, \
             \"parse_ms\": {}, \"ground_ms\": {}, \"infer_ms\": {}, \"grounding\": \"whole\", \
             \"unfounded_rounds\": {}, \"engine\": \"native\"}}}}",
            self.rule_count,
            self.ground_rules,
            self.facts,
            self.literals(),
            py_ms(self.parse_ms),
            py_ms(self.ground_ms),
            py_ms(self.infer_ms),
            self.rounds
        )?;
        w.flush()
    }
}

struct Sorted {
    text: Vec<u8>,
    ends: Vec<u32>,
    tags: Vec<u8>, // D(pos) | D(neg) << 2 | d(pos) << 4 | d(neg) << 6
}

impl Sorted {
    #[inline]
    fn get(&self, j: usize) -> &[u8] {
        let s = if j == 0 { 0 } else { self.ends[j - 1] as usize };
        &self.text[s..self.ends[j] as usize]
    }
}

/// `json.dumps(round(x, 3))`: the shortest text that reads back as the float, `.0` if whole.
fn py_ms(x: f64) -> String {
    let r = (x * 1000.0).round() / 1000.0;
    let s = format!("{r}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        s + ".0"
    }
}

/// A string's characters as `json.dumps` (ensure_ascii) writes them between the quotes.
#[inline]
fn write_escaped<W: Write>(w: &mut W, t: &[u8]) -> io::Result<()> {
    if t.iter()
        .all(|&b| (0x20..0x7f).contains(&b) && b != b'"' && b != b'\\')
    {
        return w.write_all(t);
    }
    let s = String::from_utf8_lossy(t);
    for c in s.chars() {
        match c {
            '"' => w.write_all(b"\\\"")?,
            '\\' => w.write_all(b"\\\\")?,
            '\n' => w.write_all(b"\\n")?,
            '\r' => w.write_all(b"\\r")?,
            '\t' => w.write_all(b"\\t")?,
            '\u{08}' => w.write_all(b"\\b")?,
            '\u{0c}' => w.write_all(b"\\f")?,
            ' '..='~' => w.write_all(&[c as u8])?,
            _ => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    write!(w, "\\u{u:04x}")?;
                }
            }
        }
    }
    Ok(())
}
