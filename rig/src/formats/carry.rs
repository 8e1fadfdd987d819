//! Reassembly of fixed-size words from input split at arbitrary byte boundaries.

/// Holds the bytes of an incomplete word between two `decode` calls (USB packets and file
/// chunks end anywhere).
#[derive(Clone, Debug)]
pub(crate) struct WordCarry<const N: usize> {
    bytes: [u8; N],
    len: usize,
}

impl<const N: usize> Default for WordCarry<N> {
    fn default() -> Self {
        Self {
            bytes: [0; N],
            len: 0,
        }
    }
}

impl<const N: usize> WordCarry<N> {
    /// Completes a carried word from the front of `input`. Returns the word (if one was
    /// completed) and the rest of the input, which then starts on a word boundary.
    #[inline]
    pub fn complete<'a>(&mut self, input: &'a [u8]) -> (Option<[u8; N]>, &'a [u8]) {
        if self.len == 0 {
            return (None, input);
        }
        let take = (N - self.len).min(input.len());
        self.bytes[self.len..self.len + take].copy_from_slice(&input[..take]);
        self.len += take;
        if self.len == N {
            self.len = 0;
            (Some(self.bytes), &input[take..])
        } else {
            (None, &input[take..])
        }
    }

    /// Splits `input` into its whole words and keeps the tail for the next call.
    #[inline]
    pub fn split_tail<'a>(&mut self, input: &'a [u8]) -> &'a [u8] {
        if input.is_empty() {
            // `complete` consumed everything into a still-partial word: keep it.
            return input;
        }
        debug_assert_eq!(self.len, 0, "complete() must run first");
        let whole = input.len() - input.len() % N;
        let (words, tail) = input.split_at(whole);
        self.bytes[..tail.len()].copy_from_slice(tail);
        self.len = tail.len();
        words
    }

    /// The words of `input` after those of earlier calls: a carried word completed from its
    /// front (if one was), then its whole words; the tail is kept for the next call. Adds the
    /// number of words to `count`.
    #[inline]
    pub fn words<'a>(&mut self, input: &'a [u8], count: &mut u64) -> (Option<[u8; N]>, &'a [u8]) {
        let (first, rest) = self.complete(input);
        let whole = self.split_tail(rest);
        *count += first.is_some() as u64 + (whole.len() / N) as u64;
        (first, whole)
    }

    /// Number of bytes waiting for the rest of their word.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Ends a stream (`StreamDecoder::finish`): the bytes of an incomplete last word are
    /// counted in `stats.trailing_bytes` and dropped.
    pub fn finish(&mut self, stats: &mut super::DecodeStats) {
        stats.trailing_bytes += self.pending() as u64;
        self.clear();
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }
}
