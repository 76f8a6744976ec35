//! The LCM binary encoding that generated types use: big-endian primitives, strings with a length
//! that counts the trailing NUL, arrays without padding; bounded cursors that return typed errors
//! instead of panicking on any input.

use thiserror::Error;

/// Why a string on the wire was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum StringError {
    /// The int32 length was zero or negative (it must count at least the NUL).
    #[error("length {0} is not positive (it counts the trailing NUL)")]
    BadLength(i32),
    /// The last byte was not NUL.
    #[error("missing trailing NUL")]
    MissingNul,
    /// A NUL before the end: C readers would see a shorter string.
    #[error("NUL inside the string at index {0}")]
    InteriorNul(usize),
    /// Not UTF-8.
    #[error("not valid UTF-8")]
    InvalidUtf8,
}

/// A message that could not be decoded. `ty`/`field` name the innermost struct and member being read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// The first 8 bytes are not this type's fingerprint.
    #[error("{ty}: wrong fingerprint 0x{found:016x}, expected 0x{expected:016x} (another type, or another version of this one)")]
    WrongFingerprint {
        ty: &'static str,
        expected: u64,
        found: u64,
    },
    /// The buffer ended inside a member.
    #[error("{ty}.{field}: message too short: needs {needed} bytes at offset {offset}, {available} left")]
    ShortBuffer {
        ty: &'static str,
        field: &'static str,
        offset: usize,
        needed: usize,
        available: usize,
    },
    /// A string member is malformed.
    #[error("{ty}.{field}: bad string at offset {offset}: {reason}")]
    BadString {
        ty: &'static str,
        field: &'static str,
        offset: usize,
        reason: StringError,
    },
    /// The length member of a variable array is negative.
    #[error("{ty}.{field}: negative array length {value} in member {length_member}")]
    NegativeLength {
        ty: &'static str,
        field: &'static str,
        length_member: &'static str,
        value: i64,
    },
    /// Nested structs deeper than [`MAX_DEPTH`] (only recursive types can get there).
    #[error("{ty}: structs nested deeper than {depth} levels")]
    TooDeep { ty: &'static str, depth: usize },
    /// [`crate::LcmMessage::decode`] requires the message to fill the buffer exactly.
    #[error("{ty}: {extra} unexpected bytes after the {used}-byte message")]
    TrailingBytes {
        ty: &'static str,
        used: usize,
        extra: usize,
    },
}

/// A message that could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// The caller's buffer is smaller than [`crate::LcmMessage::encoded_len`].
    #[error("{ty}: buffer of {available} bytes is too small, the message needs {needed}")]
    BufferTooSmall {
        ty: &'static str,
        needed: usize,
        available: usize,
    },
    /// A variable array's length differs from its length member.
    #[error("{ty}.{field}: array has {actual} elements but length member {length_member} says {declared}")]
    LengthMismatch {
        ty: &'static str,
        field: &'static str,
        length_member: &'static str,
        declared: i64,
        actual: usize,
    },
    /// A string contains NUL (C and Python readers would cut it there).
    #[error("{ty}.{field}: string contains a NUL byte")]
    StringContainsNul {
        ty: &'static str,
        field: &'static str,
    },
    /// A string longer than an int32 length can describe.
    #[error("{ty}.{field}: string of {len} bytes is too long for LCM")]
    StringTooLong {
        ty: &'static str,
        field: &'static str,
        len: usize,
    },
}

/// A bounded writer over a caller's buffer.
pub struct Encoder<'a> {
    buf: &'a mut [u8],
    pos: usize,
    /// The struct being written (for error messages).
    pub ty: &'static str,
    /// The member being written (for error messages).
    pub field: &'static str,
}

impl<'a> Encoder<'a> {
    /// A writer at the start of `buf`; `ty` names the message type for errors.
    pub fn new(buf: &'a mut [u8], ty: &'static str) -> Self {
        Encoder {
            buf,
            pos: 0,
            ty,
            field: "",
        }
    }
    /// Bytes written so far.
    pub fn position(&self) -> usize {
        self.pos
    }
    /// Appends raw bytes.
    pub fn put(&mut self, bytes: &[u8]) -> Result<(), EncodeError> {
        let end = self.pos.checked_add(bytes.len());
        match end.and_then(|e| self.buf.get_mut(self.pos..e)) {
            Some(dst) => {
                dst.copy_from_slice(bytes);
                self.pos += bytes.len();
                Ok(())
            }
            None => Err(EncodeError::BufferTooSmall {
                ty: self.ty,
                needed: self.pos.saturating_add(bytes.len()),
                available: self.buf.len(),
            }),
        }
    }
    /// Enters a nested struct; returns what [`Encoder::leave`] restores.
    pub fn enter(&mut self, ty: &'static str) -> (&'static str, &'static str) {
        let saved = (self.ty, self.field);
        self.ty = ty;
        saved
    }
    /// Leaves a nested struct.
    pub fn leave(&mut self, saved: (&'static str, &'static str)) {
        (self.ty, self.field) = saved;
    }
    /// Checks a variable array against its length member.
    pub fn check_len(
        &self,
        declared: i64,
        actual: usize,
        length_member: &'static str,
    ) -> Result<(), EncodeError> {
        if usize::try_from(declared).ok() == Some(actual) {
            Ok(())
        } else {
            Err(EncodeError::LengthMismatch {
                ty: self.ty,
                field: self.field,
                length_member,
                declared,
                actual,
            })
        }
    }
}

/// Deepest struct nesting a decoder accepts, so that a recursive type cannot exhaust the stack.
pub const MAX_DEPTH: usize = 64;

/// A bounded reader over received bytes.
pub struct Decoder<'a> {
    data: &'a [u8],
    pos: usize,
    depth: usize,
    /// The struct being read (for error messages).
    pub ty: &'static str,
    /// The member being read (for error messages).
    pub field: &'static str,
}

impl<'a> Decoder<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8], ty: &'static str) -> Self {
        Decoder {
            data,
            pos: 0,
            depth: 0,
            ty,
            field: "",
        }
    }
    /// Bytes consumed so far.
    pub fn position(&self) -> usize {
        self.pos
    }
    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    /// Takes `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::ShortBuffer {
                ty: self.ty,
                field: self.field,
                offset: self.pos,
                needed: n,
                available: self.remaining(),
            });
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// Takes exactly `N` bytes as an array.
    pub fn take_array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    /// Enters a nested struct; returns what [`Decoder::leave`] restores.
    pub fn enter(&mut self, ty: &'static str) -> Result<(&'static str, &'static str), DecodeError> {
        if self.depth >= MAX_DEPTH {
            return Err(DecodeError::TooDeep {
                ty,
                depth: MAX_DEPTH,
            });
        }
        self.depth += 1;
        let saved = (self.ty, self.field);
        self.ty = ty;
        Ok(saved)
    }
    /// Leaves a nested struct.
    pub fn leave(&mut self, saved: (&'static str, &'static str)) {
        self.depth = self.depth.saturating_sub(1);
        (self.ty, self.field) = saved;
    }
    /// Converts a decoded length member into an element count.
    pub fn array_len(&self, value: i64, length_member: &'static str) -> Result<usize, DecodeError> {
        usize::try_from(value).map_err(|_| DecodeError::NegativeLength {
            ty: self.ty,
            field: self.field,
            length_member,
            value,
        })
    }
    fn bad_string(&self, offset: usize, reason: StringError) -> DecodeError {
        DecodeError::BadString {
            ty: self.ty,
            field: self.field,
            offset,
            reason,
        }
    }
}

/// A value that has an LCM encoding of its own (primitives, strings, fixed arrays, structs).
/// Variable arrays are handled by generated code because their length lives in another member.
pub trait Codec: Sized {
    /// Encoded size in bytes (no fingerprint).
    fn wire_len(&self) -> usize;
    /// Writes the value.
    fn encode_one(&self, enc: &mut Encoder<'_>) -> Result<(), EncodeError>;
    /// Reads a value.
    fn decode_one(dec: &mut Decoder<'_>) -> Result<Self, DecodeError>;
    /// Zeros, empty strings, empty variable arrays.
    fn zero() -> Self;
}

macro_rules! numeric_codec {
    ($($t:ty),*) => {$(
        impl Codec for $t {
            fn wire_len(&self) -> usize {
                ::core::mem::size_of::<$t>()
            }
            fn encode_one(&self, enc: &mut Encoder<'_>) -> Result<(), EncodeError> {
                enc.put(&self.to_be_bytes())
            }
            fn decode_one(dec: &mut Decoder<'_>) -> Result<Self, DecodeError> {
                Ok(<$t>::from_be_bytes(dec.take_array()?))
            }
            fn zero() -> Self {
                0 as $t
            }
        }
    )*};
}
numeric_codec!(i8, u8, i16, i32, i64, f32, f64);

impl Codec for bool {
    fn wire_len(&self) -> usize {
        1
    }
    fn encode_one(&self, enc: &mut Encoder<'_>) -> Result<(), EncodeError> {
        enc.put(&[u8::from(*self)])
    }
    /// Any non-zero byte is true, as in lcm-gen's C and Java.
    fn decode_one(dec: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        Ok(dec.take(1)?[0] != 0)
    }
    fn zero() -> Self {
        false
    }
}

impl Codec for String {
    fn wire_len(&self) -> usize {
        4 + self.len() + 1
    }
    fn encode_one(&self, enc: &mut Encoder<'_>) -> Result<(), EncodeError> {
        if self.as_bytes().contains(&0) {
            return Err(EncodeError::StringContainsNul {
                ty: enc.ty,
                field: enc.field,
            });
        }
        let len = i32::try_from(self.len() + 1).map_err(|_| EncodeError::StringTooLong {
            ty: enc.ty,
            field: enc.field,
            len: self.len(),
        })?;
        enc.put(&len.to_be_bytes())?;
        enc.put(self.as_bytes())?;
        enc.put(&[0])
    }
    fn decode_one(dec: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let offset = dec.position();
        let len = i32::from_be_bytes(dec.take_array()?);
        let n = match usize::try_from(len) {
            Ok(n) if n > 0 => n,
            _ => return Err(dec.bad_string(offset, StringError::BadLength(len))),
        };
        let bytes = dec.take(n)?;
        let (body, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(dec.bad_string(offset, StringError::MissingNul));
        }
        if let Some(i) = body.iter().position(|&b| b == 0) {
            return Err(dec.bad_string(offset, StringError::InteriorNul(i)));
        }
        match std::str::from_utf8(body) {
            Ok(s) => Ok(s.to_string()),
            Err(_) => Err(dec.bad_string(offset, StringError::InvalidUtf8)),
        }
    }
    fn zero() -> Self {
        String::new()
    }
}

impl<T: Codec, const N: usize> Codec for [T; N] {
    fn wire_len(&self) -> usize {
        self.iter().map(Codec::wire_len).sum()
    }
    fn encode_one(&self, enc: &mut Encoder<'_>) -> Result<(), EncodeError> {
        self.iter().try_for_each(|x| x.encode_one(enc))
    }
    fn decode_one(dec: &mut Decoder<'_>) -> Result<Self, DecodeError> {
        let mut a: [T; N] = core::array::from_fn(|_| T::zero());
        for slot in a.iter_mut() {
            *slot = T::decode_one(dec)?;
        }
        Ok(a)
    }
    fn zero() -> Self {
        core::array::from_fn(|_| T::zero())
    }
}

/// Largest variable-array length that [`Sample`] produces.
pub const SAMPLE_MAX_ARRAY_LEN: u64 = 5;

/// A small deterministic generator (splitmix64) for [`Sample`]: tests, the self-check tool and
/// the fuzz tests get varied but reproducible messages without a dependency.
#[derive(Debug, Clone)]
pub struct SampleRng {
    state: u64,
    /// Struct nesting depth of the value being sampled (generated code maintains it).
    pub depth: usize,
}

impl SampleRng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SampleRng {
            state: seed,
            depth: 0,
        }
    }
    /// A variable-array length: up to [`SAMPLE_MAX_ARRAY_LEN`], and 0 below three levels of
    /// nesting so that recursive types stay finite.
    pub fn array_len(&mut self) -> u64 {
        if self.depth > 3 {
            0
        } else {
            self.below(SAMPLE_MAX_ARRAY_LEN + 1)
        }
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`; 0 gives 0).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            0
        } else {
            self.next_u64() % n
        }
    }
    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Pseudo-random values for testing: finite floats, full-range integers, UTF-8 strings without NUL,
/// and variable arrays whose length members match.
pub trait Sample {
    /// A value drawn from `rng`.
    fn sample(rng: &mut SampleRng) -> Self;
}

macro_rules! int_sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            fn sample(rng: &mut SampleRng) -> Self {
                rng.next_u64() as $t
            }
        }
    )*};
}
int_sample!(i8, u8, i16, i32, i64);

impl Sample for f64 {
    fn sample(rng: &mut SampleRng) -> Self {
        match rng.below(8) {
            0 => 0.0,
            1 => -0.0,
            2 => f64::MAX,
            3 => f64::MIN_POSITIVE,
            _ => (rng.unit() - 0.5) * 2000.0,
        }
    }
}

impl Sample for f32 {
    fn sample(rng: &mut SampleRng) -> Self {
        match rng.below(8) {
            0 => 0.0,
            1 => -0.0,
            2 => f32::MAX,
            3 => f32::MIN_POSITIVE,
            _ => ((rng.unit() - 0.5) * 2000.0) as f32,
        }
    }
}

impl Sample for bool {
    fn sample(rng: &mut SampleRng) -> Self {
        rng.below(2) == 1
    }
}

impl Sample for String {
    fn sample(rng: &mut SampleRng) -> Self {
        const CHARS: [char; 12] = ['a', 'Z', '0', ' ', '_', '/', 'é', 'ß', '→', '猫', '\n', '~'];
        (0..rng.below(12))
            .map(|_| CHARS[rng.below(CHARS.len() as u64) as usize])
            .collect()
    }
}

impl<T: Sample, const N: usize> Sample for [T; N] {
    fn sample(rng: &mut SampleRng) -> Self {
        core::array::from_fn(|_| T::sample(rng))
    }
}
