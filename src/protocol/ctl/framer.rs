//! Splits a byte stream into newline-terminated lines with a hard length
//! limit, for the control socket (both ends).
//!
//! Algorithm: bytes are copied into one buffer until a `\n`; a complete line
//! is lent out (without `\n`, and without one trailing `\r`). When a line
//! grows past [`MAX_LINE_BYTES`], the framer reports [`LineTooLong`] once,
//! drops what it buffered, and discards input up to and including the next
//! `\n`, where it resynchronises.
//!
//! Invariants: the buffer never holds more than `limit + 1` bytes (a full
//! line plus the `\r` of a CRLF split across reads), whatever a client
//! sends; every input byte is consumed exactly once; an over-long line
//! yields exactly one error; a line of exactly `limit` bytes is accepted.

/// Longest line accepted, in bytes, without its newline (64 KiB).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// A line exceeded the limit; it was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("line longer than {limit} bytes; dropped up to the next newline")]
pub struct LineTooLong {
    /// The limit.
    pub limit: usize,
}

/// The line framer of one connection.
#[derive(Debug, Clone)]
pub struct LineFramer {
    buf: Vec<u8>,
    limit: usize,
    /// Inside an over-long line: drop bytes up to the next newline.
    discarding: bool,
    /// `buf` holds the line lent out by the previous call.
    lent: bool,
}

impl Default for LineFramer {
    fn default() -> Self {
        LineFramer::new()
    }
}

impl LineFramer {
    /// A framer with the 64 KiB limit.
    pub fn new() -> Self {
        LineFramer::with_limit(MAX_LINE_BYTES)
    }

    /// A framer with another limit (tests, the client).
    pub fn with_limit(limit: usize) -> Self {
        LineFramer {
            buf: Vec::with_capacity(limit.min(4096)),
            limit,
            discarding: false,
            lent: false,
        }
    }

    /// Bytes buffered of an incomplete line.
    pub fn pending(&self) -> usize {
        if self.lent { 0 } else { self.buf.len() }
    }

    /// Consumes bytes from the front of `input` until a line is complete or
    /// an over-long line is detected, advancing `input` past what it used.
    /// Returns `None` when `input` is exhausted without either. Call it in a
    /// loop until `None`:
    ///
    /// ```
    /// # use phonotaxis::protocol::ctl::LineFramer;
    /// let mut framer = LineFramer::new();
    /// let mut rest: &[u8] = b"{\"cmd\":\"status\"}\n{\"cmd\":";
    /// let mut lines = Vec::new();
    /// while let Some(line) = framer.next_line(&mut rest) {
    ///     lines.push(line.unwrap().to_vec());
    /// }
    /// assert_eq!(lines, [b"{\"cmd\":\"status\"}".to_vec()]);
    /// assert_eq!(framer.pending(), 7);
    /// ```
    pub fn next_line(&mut self, input: &mut &[u8]) -> Option<Result<&[u8], LineTooLong>> {
        if self.lent {
            self.buf.clear();
            self.lent = false;
        }
        loop {
            if input.is_empty() {
                return None;
            }
            let newline = input.iter().position(|&b| b == b'\n');
            if self.discarding {
                match newline {
                    Some(p) => {
                        *input = &input[p + 1..];
                        self.discarding = false;
                        continue;
                    }
                    None => {
                        *input = &[];
                        return None;
                    }
                }
            }
            let (chunk, rest, complete) = match newline {
                Some(p) => (&input[..p], &input[p + 1..], true),
                None => (*input, &input[input.len()..], false),
            };
            let total = self.buf.len() + chunk.len();
            let last = chunk.last().or(self.buf.last());
            // A trailing '\r' does not count: for a complete line it is
            // stripped; for an incomplete one it may be the first half of a
            // CRLF split across reads.
            let cr = usize::from(last == Some(&b'\r'));
            if total > self.limit + cr {
                self.buf.clear();
                *input = rest;
                self.discarding = !complete;
                return Some(Err(LineTooLong { limit: self.limit }));
            }
            self.buf.extend_from_slice(chunk);
            *input = rest;
            if !complete {
                return None;
            }
            if self.buf.last() == Some(&b'\r') {
                self.buf.pop();
            }
            self.lent = true;
            return Some(Ok(&self.buf));
        }
    }

    /// At end of stream: the last line if it had no newline (`echo -n … |
    /// nc -U` sends none). Empty when nothing is pending.
    pub fn finish(&mut self) -> Option<&[u8]> {
        if self.lent {
            self.buf.clear();
            self.lent = false;
        }
        self.discarding = false;
        if self.buf.is_empty() {
            return None;
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        self.lent = true;
        Some(&self.buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(f: &mut LineFramer, chunks: &[&[u8]]) -> Vec<Result<Vec<u8>, LineTooLong>> {
        let mut out = Vec::new();
        for c in chunks {
            let mut rest = *c;
            while let Some(l) = f.next_line(&mut rest) {
                out.push(l.map(<[u8]>::to_vec));
            }
            assert!(rest.is_empty());
        }
        out
    }

    #[test]
    fn splits_across_chunks_and_strips_crlf() {
        let mut f = LineFramer::with_limit(10);
        let out = run(&mut f, &[b"ab", b"c\r", b"\nde\n\n", b"f"]);
        assert_eq!(out, [Ok(b"abc".to_vec()), Ok(b"de".to_vec()), Ok(vec![])]);
        assert_eq!(f.pending(), 1);
        assert_eq!(f.finish(), Some(&b"f"[..]));
        assert_eq!(f.finish(), None);
    }

    #[test]
    fn limit_is_inclusive_and_overlong_line_errors_once_then_resyncs() {
        let mut f = LineFramer::with_limit(4);
        let out = run(&mut f, &[b"abcd\n", b"abc", b"de", b"fghij", b"kl\nok\n"]);
        assert_eq!(
            out,
            [
                Ok(b"abcd".to_vec()),
                Err(LineTooLong { limit: 4 }),
                Ok(b"ok".to_vec())
            ]
        );
        // Over-long and terminated in the same chunk.
        let out = run(&mut f, &[b"abcdefgh\nxy\n"]);
        assert_eq!(out, [Err(LineTooLong { limit: 4 }), Ok(b"xy".to_vec())]);
    }

    #[test]
    fn crlf_split_at_the_limit_is_accepted() {
        let mut f = LineFramer::with_limit(4);
        let out = run(&mut f, &[b"abcd\r", b"\n"]);
        assert_eq!(out, [Ok(b"abcd".to_vec())]);
    }

    #[test]
    fn buffer_stays_bounded() {
        let mut f = LineFramer::with_limit(1000);
        let junk = vec![b'x'; 10_000];
        for _ in 0..100 {
            run(&mut f, &[&junk]);
            assert!(f.pending() <= 1001);
            assert!(f.buf.capacity() <= 2002);
        }
    }
}
