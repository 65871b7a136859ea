//! Lossless compression of one stereo audio period: FLAC's fixed linear
//! predictors with a Rice-coded residual.
//!
//! Algorithm, per channel of a period: try the fixed polynomial predictors
//! of order 0–3 (x̂ₙ = 0, xₙ₋₁, 2xₙ₋₁ − xₙ₋₂, 3xₙ₋₁ − 3xₙ₋₂ + xₙ₋₃), keep the
//! one with the smallest sum of absolute residuals, choose the Rice
//! parameter k from the mean absolute residual, and write: the order (2
//! bits), k (6 bits), the `order` warm-up samples verbatim (32 bits each),
//! then each zigzag-mapped residual as a unary quotient and k low bits. A
//! quotient of [`ESCAPE_Q`] or more is written as `ESCAPE_Q` ones followed
//! by the residual's 64 raw bits, so no input can blow up the output.
//!
//! Stereo: left/right, or FLAC's mid/side (mid = (L + R) >> 1, side =
//! L − R; exact, the side's low bit restores the mid's), whichever codes
//! smaller for the period. The four channels' exact lengths are counted
//! first (a [`Plan`] each), and only the chosen pair is written.
//!
//! Format of a message: `version: u8 = 2`, `format: u8` (0 = S16, 1 = S32,
//! 2 = f32 bit patterns), `frames: u32 LE`, `stereo: u8` (0 = L/R, 1 =
//! M/S), then the two channels' bit streams, each padded to a byte.
//! Channel 0 is the LEFT microphone.
//!
//! Invariants: `decode(encode(x)) == x` for every input (property-tested);
//! arithmetic is in i64, so order-3 residuals of i32 samples cannot
//! overflow. Nothing here is tuned to a recording.

use super::RecordError;

/// Sample format of an encoded period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleFormat {
    /// Signed 16 bit.
    I16 = 0,
    /// Signed 32 bit.
    I32 = 1,
    /// IEEE f32, stored as its bit pattern.
    F32Bits = 2,
}

/// Quotients from here on are escaped to raw 64-bit residuals.
const ESCAPE_Q: u64 = 32;

struct BitWriter<'a> {
    out: &'a mut Vec<u8>,
    acc: u64,
    n: u32,
}

impl<'a> BitWriter<'a> {
    fn new(out: &'a mut Vec<u8>) -> Self {
        BitWriter { out, acc: 0, n: 0 }
    }
    /// Writes the low `bits` bits of `v` (bits ≤ 32), most significant first.
    fn put(&mut self, v: u64, bits: u32) {
        debug_assert!(bits <= 32);
        if bits == 0 {
            return;
        }
        // `n` < 32 between calls, so the shift keeps every pending bit.
        self.acc = (self.acc << bits) | (v & ((1u64 << bits) - 1));
        self.n += bits;
        if self.n >= 32 {
            self.n -= 32;
            let word = (self.acc >> self.n) as u32;
            self.out.extend_from_slice(&word.to_be_bytes());
        }
    }
    fn put64(&mut self, v: u64) {
        self.put(v >> 32, 32);
        self.put(v & 0xFFFF_FFFF, 32);
    }
    fn ones(&mut self, mut count: u64) {
        while count >= 32 {
            self.put(0xFFFF_FFFF, 32);
            count -= 32;
        }
        self.put((1u64 << count) - 1, count as u32);
    }
    /// Flushes the pending bits, the last byte padded with zeros.
    fn finish(self) {
        let mut n = self.n;
        while n >= 8 {
            n -= 8;
            self.out.push((self.acc >> n) as u8);
        }
        if n > 0 {
            self.out.push((self.acc << (8 - n)) as u8);
        }
    }
}

/// Reads MSB-first bit fields through a 64-bit window: one unaligned
/// big-endian load per field, the unary quotient by `leading_ones`.
struct BitReader<'a> {
    data: &'a [u8],
    pos_bits: usize,
}

impl<'a> BitReader<'a> {
    /// Bits left in the stream.
    fn remaining(&self) -> usize {
        (self.data.len() * 8).saturating_sub(self.pos_bits)
    }
    /// The next 64 bits, MSB first, zero past the end (callers check
    /// [`Self::remaining`] before consuming).
    fn peek64(&self) -> u64 {
        let (byte, shift) = (self.pos_bits / 8, self.pos_bits % 8);
        // Nine bytes hold any 64 bits from a bit offset; near the end of
        // the stream the missing ones are zero.
        let w = match self.data.get(byte..byte + 9) {
            Some(&[a, b, c, d, e, f, g, h, i]) => [a, b, c, d, e, f, g, h, i],
            _ => {
                let mut w = [0u8; 9];
                let tail = self.data.get(byte..).unwrap_or_default();
                let n = tail.len().min(9);
                w[..n].copy_from_slice(&tail[..n]);
                w
            }
        };
        let hi = u64::from_be_bytes([w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]]);
        (hi << shift) | (u64::from(w[8]) >> (8 - shift))
    }
    fn take(&mut self, bits: usize) -> Result<(), RecordError> {
        if bits > self.remaining() {
            return Err(RecordError::Audio("truncated bit stream"));
        }
        self.pos_bits += bits;
        Ok(())
    }
    /// The next `bits` bits (≤ 64) as a number.
    fn get(&mut self, bits: u32) -> Result<u64, RecordError> {
        if bits == 0 {
            return Ok(0);
        }
        let v = self.peek64() >> (64 - bits);
        self.take(bits as usize)?;
        Ok(v)
    }
    /// A unary quotient: ones ended by a zero, or [`ESCAPE_Q`] ones and no
    /// zero (the escape).
    fn unary(&mut self) -> Result<u64, RecordError> {
        let ones = u64::from(self.peek64().leading_ones());
        if ones >= ESCAPE_Q {
            self.take(ESCAPE_Q as usize)?;
            return Ok(ESCAPE_Q);
        }
        self.take(ones as usize + 1)?;
        Ok(ones)
    }
    fn align(&mut self) {
        self.pos_bits = self.pos_bits.div_ceil(8) * 8;
    }
}

fn zigzag(r: i64) -> u64 {
    ((r << 1) ^ (r >> 63)) as u64
}

fn unzigzag(u: u64) -> i64 {
    ((u >> 1) as i64) ^ -((u & 1) as i64)
}

fn predict(x: &[i64], n: usize, order: usize) -> i64 {
    match order {
        0 => 0,
        1 => x[n - 1],
        2 => 2 * x[n - 1] - x[n - 2],
        _ => 3 * x[n - 1] - 3 * x[n - 2] + x[n - 3],
    }
}

/// Calls `f` with each residual of predictor `order` over `x` (from sample
/// `order` on), the order matched once, not per sample. `order` ≤ 3 and
/// ≤ `x.len()`.
fn for_each_residual(x: &[i64], order: usize, mut f: impl FnMut(i64)) {
    let (a, b, c) = (
        x,
        x.get(1..).unwrap_or_default(),
        x.get(2..).unwrap_or_default(),
    );
    match order {
        0 => x.iter().for_each(|&s| f(s)),
        1 => b.iter().zip(a).for_each(|(&s, &p1)| f(s - p1)),
        2 => c
            .iter()
            .zip(b)
            .zip(a)
            .for_each(|((&s, &p1), &p2)| f(s - 2 * p1 + p2)),
        _ => x
            .get(3..)
            .unwrap_or_default()
            .iter()
            .zip(c)
            .zip(b)
            .zip(a)
            .for_each(|(((&s, &p1), &p2), &p3)| f(s - 3 * p1 + 3 * p2 - p3)),
    }
}

/// The summed absolute residual of each predictor order 0–3 over `x`
/// (order `k` from sample `k` on, as [`predict`] defines it). The samples
/// are i32 or the difference of two (33 bits), so a residual stays below
/// 2^36: blocks of 4096 add up in `u64` without overflow (and vectorize),
/// and the blocks in `u128`, so no length can overflow the total.
fn residual_costs(x: &[i64]) -> [u128; 4] {
    let mut cost = [0u128; 4];
    for (n, &s) in x.iter().enumerate().take(3) {
        for (k, c) in cost.iter_mut().enumerate().take(n + 1) {
            *c += u128::from((s - predict(x, n, k)).unsigned_abs());
        }
    }
    if x.len() < 4 {
        return cost;
    }
    const BLOCK: usize = 4096;
    let mut start = 3;
    while start < x.len() {
        let end = (start + BLOCK).min(x.len());
        // x[n], x[n−1], x[n−2], x[n−3] for n in start..end.
        let (a, b) = (&x[start..end], &x[start - 1..end - 1]);
        let (c, d) = (&x[start - 2..end - 2], &x[start - 3..end - 3]);
        let mut part = [0u64; 4];
        for (((&a, &b), &c), &d) in a.iter().zip(b).zip(c).zip(d) {
            part[0] += a.unsigned_abs();
            part[1] += (a - b).unsigned_abs();
            part[2] += (a - 2 * b + c).unsigned_abs();
            part[3] += (a - 3 * b + 3 * c - d).unsigned_abs();
        }
        for (c, p) in cost.iter_mut().zip(part) {
            *c += u128::from(p);
        }
        start = end;
    }
    cost
}

/// How one channel is coded: the predictor order, the Rice parameter, and
/// the exact length of its bit stream in bytes (padding included).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Plan {
    order: usize,
    k: u32,
    bytes: usize,
}

/// The bits of one zigzag-mapped residual `u` under Rice parameter `k`.
fn code_bits(u: u64, k: u32) -> u64 {
    let q = u >> k;
    if q >= ESCAPE_Q {
        ESCAPE_Q + 64
    } else {
        q + 1 + u64::from(k)
    }
}

/// Chooses the order (smallest summed absolute residual) and k (from the
/// mean), and counts the bits [`write_channel`] will write, without
/// writing them: the stereo choice needs only the lengths.
fn plan_channel(x: &[i64]) -> Plan {
    let costs = residual_costs(x);
    let mut best = (0usize, u128::MAX);
    for (order, &cost) in costs.iter().enumerate().take(x.len().min(3) + 1) {
        if cost < best.1 {
            best = (order, cost);
        }
    }
    let order = best.0;
    let count = (x.len() - order).max(1) as u128;
    // The zigzag map doubles magnitudes: the mean coded value is about
    // twice the mean absolute residual, and k ≈ log2 of that mean is the
    // Rice parameter that minimizes the expected length.
    let mean = 2 * best.1 / count;
    let k = (128 - mean.leading_zeros()).saturating_sub(1).min(40);
    let mut body = 0u64;
    for_each_residual(x, order, |r| body += code_bits(zigzag(r), k));
    let bits = 8 + 64 * order as u64 + body;
    Plan {
        order,
        k,
        bytes: bits.div_ceil(8) as usize,
    }
}

/// Writes `x` as `plan` says: exactly `plan.bytes` bytes.
fn write_channel(x: &[i64], plan: Plan, out: &mut Vec<u8>) {
    let Plan { order, k, .. } = plan;
    let mut w = BitWriter::new(out);
    w.put(order as u64, 2);
    w.put(u64::from(k), 6);
    // Warm-up samples in 64 bits: a side channel of i32 samples (L − R)
    // needs 33.
    for &s in &x[..order] {
        w.put64(s as u64);
    }
    for_each_residual(x, order, |r| {
        let u = zigzag(r);
        let q = u >> k;
        if q >= ESCAPE_Q {
            w.ones(ESCAPE_Q);
            w.put64(u);
        } else if q + 1 + u64::from(k) <= 32 {
            // The common code in one field: q ones, the zero, k low bits.
            let ones = ((1u64 << q) - 1) << (k + 1);
            w.put(ones | (u & ((1u64 << k) - 1)), (q + 1) as u32 + k);
        } else {
            w.ones(q);
            w.put(0, 1);
            if k > 32 {
                w.put(u >> 32 & ((1u64 << (k - 32)) - 1), k - 32);
                w.put(u & 0xFFFF_FFFF, 32);
            } else {
                w.put(u, k);
            }
        }
    });
    w.finish();
}

fn decode_channel(r: &mut BitReader<'_>, x: &mut [i64]) -> Result<(), RecordError> {
    let order = r.get(2)? as usize;
    let k = r.get(6)? as u32;
    if order > x.len() || k > 40 {
        return Err(RecordError::Audio("bad channel header"));
    }
    for s in x.iter_mut().take(order) {
        *s = r.get(64)? as i64;
    }
    for n in order..x.len() {
        let q = r.unary()?;
        let u = if q == ESCAPE_Q {
            r.get(64)?
        } else {
            (q << k) | r.get(k)?
        };
        x[n] = unzigzag(u) + predict(x, n, order);
    }
    r.align();
    Ok(())
}

/// The encoder's scratch: the four candidate channels of a period, kept
/// between periods so that encoding allocates only while the periods grow
/// (the recorder thread encodes ~94 periods a second).
#[derive(Debug, Default, Clone)]
pub struct Encoder {
    l: Vec<i64>,
    r: Vec<i64>,
    mid: Vec<i64>,
    side: Vec<i64>,
}

impl Encoder {
    /// Encodes interleaved stereo samples (widened to i64; an unpaired
    /// last sample is dropped) of `format` into `out`: left/right or
    /// FLAC's mid/side (mid = (L + R) >> 1, side = L − R), whichever is
    /// smaller for this period (from the exact lengths of the four plans;
    /// only the chosen pair is written).
    pub(crate) fn encode(
        &mut self,
        interleaved: impl IntoIterator<Item = i64>,
        format: SampleFormat,
        out: &mut Vec<u8>,
    ) {
        let Encoder { l, r, mid, side } = self;
        for v in [&mut *l, &mut *r, &mut *mid, &mut *side] {
            v.clear();
        }
        let mut it = interleaved.into_iter();
        while let (Some(a), Some(b)) = (it.next(), it.next()) {
            l.push(a);
            r.push(b);
            mid.push((a + b) >> 1);
            side.push(a - b);
        }
        let frames = l.len();
        let (pl, pr) = (plan_channel(l), plan_channel(r));
        let (pm, ps) = (plan_channel(mid), plan_channel(side));
        let ms = pm.bytes + ps.bytes < pl.bytes + pr.bytes;
        let body = if ms {
            pm.bytes + ps.bytes
        } else {
            pl.bytes + pr.bytes
        };
        out.reserve(7 + body);
        out.push(2);
        out.push(format as u8);
        out.extend_from_slice(&(frames as u32).to_le_bytes());
        out.push(u8::from(ms));
        if ms {
            write_channel(mid, pm, out);
            write_channel(side, ps, out);
        } else {
            write_channel(l, pl, out);
            write_channel(r, pr, out);
        }
    }

    /// Encodes interleaved S16 stereo.
    pub fn encode_i16(&mut self, interleaved: &[i16], out: &mut Vec<u8>) {
        let w = interleaved.iter().map(|&s| i64::from(s));
        self.encode(w, SampleFormat::I16, out);
    }

    /// Encodes interleaved S32 stereo.
    pub(crate) fn encode_i32(&mut self, interleaved: &[i32], out: &mut Vec<u8>) {
        let w = interleaved.iter().map(|&s| i64::from(s));
        self.encode(w, SampleFormat::I32, out);
    }
}

/// Encodes interleaved S16 stereo (with a scratch of its own: it
/// allocates; [`Encoder`] keeps its scratch).
pub fn encode_i16(interleaved: &[i16], out: &mut Vec<u8>) {
    Encoder::default().encode_i16(interleaved, out);
}

/// Encodes interleaved S32 stereo (a scratch of its own, as
/// [`encode_i16`]).
#[cfg(test)]
pub(crate) fn encode_i32(interleaved: &[i32], out: &mut Vec<u8>) {
    Encoder::default().encode_i32(interleaved, out);
}

/// Encodes interleaved f32 stereo by bit pattern (lossless, compresses
/// poorly: the simulator and ALSA deliver integers by default).
#[cfg(test)]
pub(crate) fn encode_f32(interleaved: &[f32], out: &mut Vec<u8>) {
    let w = interleaved.iter().map(|&s| i64::from(s.to_bits() as i32));
    Encoder::default().encode(w, SampleFormat::F32Bits, out);
}

/// A decoded period: interleaved samples in their format.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    /// S16 samples.
    I16(Vec<i16>),
    /// S32 samples.
    I32(Vec<i32>),
    /// f32 samples.
    F32(Vec<f32>),
}

/// Decodes one message written by the `encode_*` functions.
pub fn decode(msg: &[u8]) -> Result<Decoded, RecordError> {
    let (&version, rest) = msg.split_first().ok_or(RecordError::Audio("empty"))?;
    if version != 2 {
        return Err(RecordError::Audio("unknown audio codec version"));
    }
    let (&format, rest) = rest.split_first().ok_or(RecordError::Audio("no format"))?;
    let frames_b: [u8; 4] = rest
        .get(..4)
        .and_then(|b| b.try_into().ok())
        .ok_or(RecordError::Audio("no frame count"))?;
    let frames = u32::from_le_bytes(frames_b) as usize;
    if frames > 1 << 20 {
        return Err(RecordError::Audio("implausible frame count"));
    }
    let (&mode, body) = rest[4..]
        .split_first()
        .ok_or(RecordError::Audio("no stereo mode"))?;
    let mut r = BitReader {
        data: body,
        pos_bits: 0,
    };
    let mut ch = [vec![0i64; frames], vec![0i64; frames]];
    for c in &mut ch {
        decode_channel(&mut r, c)?;
    }
    match mode {
        0 => {}
        1 => {
            let [a, b] = &mut ch;
            for (m, s) in a.iter_mut().zip(b.iter_mut()) {
                let (mid, side) = (*m, *s);
                let m2 = (mid << 1) | (side & 1);
                *m = (m2 + side) >> 1;
                *s = (m2 - side) >> 1;
            }
        }
        _ => return Err(RecordError::Audio("unknown stereo mode")),
    }
    let inter = (0..frames).flat_map(|i| [ch[0][i], ch[1][i]]);
    Ok(match format {
        0 => Decoded::I16(inter.map(|s| s as i16).collect()),
        1 => Decoded::I32(inter.map(|s| s as i32).collect()),
        2 => Decoded::F32(inter.map(|s| f32::from_bits(s as i32 as u32)).collect()),
        _ => return Err(RecordError::Audio("unknown sample format")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn i32_extremes_round_trip_through_mid_side() {
        // L − R of opposite full-scale samples needs 33 bits; the warm-up
        // samples used to be stored in 32 (found by i32_round_trips).
        let x = [
            575_913_781,
            -1_571_569_867,
            0,
            -331_488_488,
            536_870_912,
            0,
            i32::MAX,
            i32::MIN,
            i32::MIN,
            i32::MAX,
        ];
        let mut out = Vec::new();
        encode_i32(&x, &mut out);
        assert_eq!(decode(&out).unwrap(), Decoded::I32(x.to_vec()));
    }

    proptest! {
        #[test]
        fn i16_round_trips(x in proptest::collection::vec(any::<i16>(), 0..600)) {
            let x = &x[..x.len() / 2 * 2];
            let mut out = Vec::new();
            encode_i16(x, &mut out);
            prop_assert_eq!(decode(&out).unwrap(), Decoded::I16(x.to_vec()));
        }

        #[test]
        fn i32_round_trips(x in proptest::collection::vec(any::<i32>(), 0..600)) {
            let x = &x[..x.len() / 2 * 2];
            let mut out = Vec::new();
            encode_i32(x, &mut out);
            prop_assert_eq!(decode(&out).unwrap(), Decoded::I32(x.to_vec()));
        }

        #[test]
        fn one_pass_costs_are_the_per_order_sums(
            x in proptest::collection::vec(any::<i32>(), 0..9000),
            side in any::<bool>(),
        ) {
            // Sides of full-scale stereo (33 bits) as well as plain i32, and
            // lengths past one 4096-sample block.
            let x: Vec<i64> = if side {
                x.windows(2).map(|w| i64::from(w[0]) - i64::from(w[1])).collect()
            } else {
                x.iter().map(|&s| i64::from(s)).collect()
            };
            let costs = residual_costs(&x);
            for (order, &cost) in costs.iter().enumerate() {
                let naive: u128 = (order..x.len())
                    .map(|n| u128::from((x[n] - predict(&x, n, order)).unsigned_abs()))
                    .sum();
                prop_assert_eq!(cost, naive, "order {}", order);
                let mut fast = Vec::new();
                if order <= x.len() {
                    for_each_residual(&x, order, |r| fast.push(r));
                }
                let slow: Vec<i64> = (order..x.len()).map(|n| x[n] - predict(&x, n, order)).collect();
                prop_assert_eq!(fast, slow, "order {}", order);
            }
        }

        #[test]
        fn a_plan_counts_exactly_the_bytes_written_and_the_smaller_pair_wins(
            x in proptest::collection::vec(any::<i32>(), 0..1200),
            shift in 0u32..24,
        ) {
            // Full-scale noise (escapes, k up to 32) down to small samples.
            let x: Vec<i64> = x.iter().map(|&s| i64::from(s >> shift)).collect();
            let x = &x[..x.len() / 2 * 2];
            let l: Vec<i64> = x.chunks_exact(2).map(|f| f[0]).collect();
            let r: Vec<i64> = x.chunks_exact(2).map(|f| f[1]).collect();
            let m: Vec<i64> = l.iter().zip(&r).map(|(a, b)| (a + b) >> 1).collect();
            let d: Vec<i64> = l.iter().zip(&r).map(|(a, b)| a - b).collect();
            let mut len = [0usize; 4];
            for (c, n) in [&l, &r, &m, &d].into_iter().zip(&mut len) {
                let (plan, mut out) = (plan_channel(c), Vec::new());
                write_channel(c, plan, &mut out);
                prop_assert_eq!(out.len(), plan.bytes);
                *n = out.len();
            }
            let mut msg = Vec::new();
            Encoder::default().encode(x.iter().copied(), SampleFormat::I32, &mut msg);
            prop_assert_eq!(msg.len(), 7 + (len[0] + len[1]).min(len[2] + len[3]));
            let narrow: Vec<i32> = x.iter().map(|&s| s as i32).collect();
            prop_assert_eq!(decode(&msg).unwrap(), Decoded::I32(narrow));
        }

        #[test]
        fn garbage_never_panics(b in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode(&b);
        }
    }

    #[test]
    fn every_truncation_is_an_error_never_a_different_signal() {
        // White-ish noise and a tone: long quotients, escapes, short codes.
        let mut x: Vec<i32> = (0..400i32)
            .map(|i| (i * 7919 % 65_521 - 32_000) * 60_000)
            .collect();
        x.extend((0..400).map(|i| ((f64::from(i) * 0.05).sin() * 1e6) as i32));
        let mut msg = Vec::new();
        encode_i32(&x, &mut msg);
        assert_eq!(decode(&msg).unwrap(), Decoded::I32(x));
        for cut in 0..msg.len() {
            assert!(decode(&msg[..cut]).is_err(), "a {cut}-byte prefix decoded");
        }
    }

    #[test]
    fn the_bit_reader_reads_fields_across_byte_boundaries() {
        let data = [0b1011_0011, 0b1111_0000, 0xAB, 0xCD];
        let mut r = BitReader {
            data: &data,
            pos_bits: 0,
        };
        assert_eq!(r.get(3).unwrap(), 0b101);
        assert_eq!(r.unary().unwrap(), 1); // 1, then its 0
        assert_eq!(r.get(2).unwrap(), 0b01);
        assert_eq!(r.unary().unwrap(), 5); // 1 | 1111 across the byte, then 0
        assert_eq!(r.get(3).unwrap(), 0);
        assert_eq!(r.get(16).unwrap(), 0xABCD);
        assert!(r.get(1).is_err());
        assert_eq!(r.get(0).unwrap(), 0);
    }

    #[test]
    fn f32_round_trips_bit_exactly() {
        let x = [0.0f32, -0.0, 1.0, f32::NAN, 1e-30, -3.5];
        let mut out = Vec::new();
        encode_f32(&x, &mut out);
        let Ok(Decoded::F32(y)) = decode(&out) else {
            panic!("not f32")
        };
        assert!(x.iter().zip(&y).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn a_smooth_tone_compresses_well_below_raw() {
        let x: Vec<i16> = (0..1024)
            .map(|i| (f64::from(i / 2) * 0.05).sin() * 8000.0)
            .map(|v| v as i16)
            .collect();
        let mut out = Vec::new();
        encode_i16(&x, &mut out);
        assert!(out.len() * 10 < x.len() * 2 * 4, "{} bytes", out.len());
        assert_eq!(decode(&out).unwrap(), Decoded::I16(x));
    }
}
