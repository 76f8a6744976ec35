//! Mini Cheetah LCM wire types, generated at build time from `lcm/*.lcm`, plus a safe transport
//! over Debian's liblcm ([`Lcm`]) and LCM log files ([`log`]).
//!
//! Naming: an LCM type `leg_control_command_lcmt` becomes [`LegControlCommandLcmt`]; members are
//! snake_case (`vWorld` becomes `v_world`); constants are associated constants
//! (`JumpRequestLcmt::MOTION_FRONT_JUMP`). Fixed arrays are Rust arrays, variable arrays `Vec`s whose
//! length member must match at encode time.
//!
//! Decoding policy: [`LcmMessage::decode`] wants exactly one message (trailing bytes are an error);
//! [`LcmMessage::decode_prefix`] accepts trailing bytes, as lcm-gen's C decoders do.

extern crate self as cheetah_lcm;

#[path = "../codegen/mod.rs"]
pub mod codegen;
pub mod log;
mod sys;
pub mod transport;
pub mod wire;

pub use transport::{Lcm, LcmError, RecvInfo, Subscription};
pub use wire::{DecodeError, EncodeError};

/// Name and fingerprint of a generated type (see [`ALL_TYPES`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TypeInfo {
    /// The LCM type name, as in the `.lcm` file.
    pub lcm_name: &'static str,
    /// The Rust type name.
    pub rust_name: &'static str,
    /// The fingerprint.
    pub fingerprint: u64,
}

/// An LCM message type: encode and decode with the fingerprint first.
pub trait LcmMessage:
    wire::Codec + wire::Sample + Clone + std::fmt::Debug + PartialEq + Default + 'static
{
    /// The LCM type name.
    const LCM_TYPE_NAME: &'static str;
    /// The fingerprint written big-endian before the body.
    const FINGERPRINT: u64;

    /// Bytes needed to encode `self`, fingerprint included.
    fn encoded_len(&self) -> usize {
        8 + wire::Codec::wire_len(self)
    }

    /// Encodes into the start of `buf`; returns the bytes written.
    fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError> {
        let needed = self.encoded_len();
        if buf.len() < needed {
            return Err(EncodeError::BufferTooSmall {
                ty: Self::LCM_TYPE_NAME,
                needed,
                available: buf.len(),
            });
        }
        let mut enc = wire::Encoder::new(buf, Self::LCM_TYPE_NAME);
        enc.put(&Self::FINGERPRINT.to_be_bytes())?;
        wire::Codec::encode_one(self, &mut enc)?;
        Ok(enc.position())
    }

    /// Encodes into a new vector of exactly [`LcmMessage::encoded_len`] bytes.
    fn encode_to_vec(&self) -> Result<Vec<u8>, EncodeError> {
        let mut v = vec![0u8; self.encoded_len()];
        let n = self.encode(&mut v)?;
        v.truncate(n);
        Ok(v)
    }

    /// Decodes one message that fills `data` exactly.
    fn decode(data: &[u8]) -> Result<Self, DecodeError> {
        let (msg, used) = Self::decode_prefix(data)?;
        if used != data.len() {
            return Err(DecodeError::TrailingBytes {
                ty: Self::LCM_TYPE_NAME,
                used,
                extra: data.len() - used,
            });
        }
        Ok(msg)
    }

    /// Decodes one message from the start of `data`; returns it and the bytes it used.
    fn decode_prefix(data: &[u8]) -> Result<(Self, usize), DecodeError> {
        let mut dec = wire::Decoder::new(data, Self::LCM_TYPE_NAME);
        dec.field = "(fingerprint)";
        let found = u64::from_be_bytes(dec.take_array()?);
        if found != Self::FINGERPRINT {
            return Err(DecodeError::WrongFingerprint {
                ty: Self::LCM_TYPE_NAME,
                expected: Self::FINGERPRINT,
                found,
            });
        }
        let msg = <Self as wire::Codec>::decode_one(&mut dec)?;
        Ok((msg, dec.position()))
    }
}

include!(concat!(env!("OUT_DIR"), "/lcm_types.rs"));
