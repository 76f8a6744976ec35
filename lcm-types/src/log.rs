//! LCM log files as written by `lcm-logger` and read by `lcm-logplayer` (and liblcm's `file://`):
//! no header; each event is sync word 0xEDA1DA01, i64 event number, i64 timestamp (µs since the
//! epoch), i32 channel length, i32 data length, channel bytes (no NUL), data; big-endian.
//!
//! The reader resynchronises on the sync word after garbage or an implausible header (channel
//! length outside 1..=999, negative data length) and reports a truncated last event as
//! [`LogError::Truncated`] once, then end of file. The file writer writes `NAME.tmp` and renames it
//! to `NAME` on [`LogWriter::finish`], so a log is either complete or absent.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::LcmMessage;

/// The word that starts every event.
pub const SYNC_WORD: u32 = 0xEDA1_DA01;
/// Longest channel name a log event may carry (liblcm's reader limit).
pub const MAX_LOG_CHANNEL_LEN: usize = 999;

/// One logged message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// Sequence number in the file (lcm-logger counts from 0).
    pub event_number: i64,
    /// Receive time, microseconds since the Unix epoch.
    pub timestamp_us: i64,
    /// The channel (log channels are ASCII; other bytes are replaced).
    pub channel: String,
    /// The encoded message.
    pub data: Vec<u8>,
}

impl LogEvent {
    /// Decodes the payload as `T`.
    pub fn decode<T: LcmMessage>(&self) -> Result<T, crate::DecodeError> {
        T::decode(&self.data)
    }
}

/// Log file errors; `path` is the file (or `<stream>`).
#[derive(Debug, Error)]
pub enum LogError {
    /// An I/O error.
    #[error("{path}: {source}")]
    Io { path: String, source: io::Error },
    /// The file ends inside an event.
    #[error("{path}: truncated event at byte {offset} (the log was cut short)")]
    Truncated { path: String, offset: u64 },
    /// A channel the format (or LCM) cannot carry.
    #[error("{path}: invalid channel {channel:?}: {reason}")]
    InvalidChannel {
        path: String,
        channel: String,
        reason: &'static str,
    },
    /// A payload larger than an i32 length.
    #[error("{path}: event data of {len} bytes is too large")]
    DataTooLarge { path: String, len: usize },
    /// A message could not be encoded.
    #[error("{path}: {source}")]
    Encode {
        path: String,
        source: crate::EncodeError,
    },
}

/// Reads events from any byte stream.
pub struct LogReader<R: Read> {
    r: R,
    path: String,
    /// Bytes read ahead and given back while resynchronising (read before `r`).
    pushback: VecDeque<u8>,
    offset: u64,
    skipped: u64,
    done: bool,
}

impl LogReader<BufReader<File>> {
    /// Opens a log file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let p = path.as_ref();
        let f = File::open(p).map_err(|source| LogError::Io {
            path: p.display().to_string(),
            source,
        })?;
        Ok(LogReader::with_name(
            BufReader::new(f),
            p.display().to_string(),
        ))
    }
}

#[derive(PartialEq)]
enum Fill {
    Full,
    Eof,
    Partial,
}

impl<R: Read> LogReader<R> {
    /// Reads from a stream; errors name it `<stream>`.
    pub fn new(r: R) -> Self {
        Self::with_name(r, "<stream>".to_string())
    }

    /// Reads from a stream; errors name it `name`.
    pub fn with_name(r: R, name: String) -> Self {
        LogReader {
            r,
            path: name,
            pushback: VecDeque::new(),
            offset: 0,
            skipped: 0,
            done: false,
        }
    }

    /// Bytes skipped while resynchronising so far.
    pub fn skipped_bytes(&self) -> u64 {
        self.skipped
    }

    fn io(&self, source: io::Error) -> LogError {
        LogError::Io {
            path: self.path.clone(),
            source,
        }
    }

    fn fill(&mut self, buf: &mut [u8]) -> Result<Fill, LogError> {
        let mut got = 0;
        while got < buf.len() {
            if let Some(b) = self.pushback.pop_front() {
                buf[got] = b;
                got += 1;
                continue;
            }
            match self.r.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io(e)),
            }
        }
        self.offset += got as u64;
        Ok(if got == buf.len() {
            Fill::Full
        } else if got == 0 {
            Fill::Eof
        } else {
            Fill::Partial
        })
    }

    fn unread(&mut self, bytes: &[u8]) {
        for &b in bytes.iter().rev() {
            self.pushback.push_front(b);
        }
        self.offset -= bytes.len() as u64;
    }

    fn truncated(&mut self, offset: u64) -> LogError {
        self.done = true;
        LogError::Truncated {
            path: self.path.clone(),
            offset,
        }
    }

    /// The next event, `Ok(None)` at the end.
    pub fn next_event(&mut self) -> Result<Option<LogEvent>, LogError> {
        if self.done {
            return Ok(None);
        }
        loop {
            let start = self.offset;
            let mut window = [0u8; 4];
            match self.fill(&mut window)? {
                Fill::Full => {}
                Fill::Eof => {
                    self.done = true;
                    return Ok(None);
                }
                Fill::Partial => return Err(self.truncated(start)),
            }
            // Slide byte by byte to the next sync word.
            while u32::from_be_bytes(window) != SYNC_WORD {
                let mut b = [0u8; 1];
                if self.fill(&mut b)? != Fill::Full {
                    self.skipped += 4;
                    self.done = true;
                    return Ok(None);
                }
                self.skipped += 1;
                window = [window[1], window[2], window[3], b[0]];
            }
            let event_start = self.offset - 4;
            let mut header = [0u8; 24];
            if self.fill(&mut header)? != Fill::Full {
                return Err(self.truncated(event_start));
            }
            let word = |i: usize| [header[i], header[i + 1], header[i + 2], header[i + 3]];
            let event_number = (i64::from(i32::from_be_bytes(word(0))) << 32)
                | i64::from(u32::from_be_bytes(word(4)));
            let timestamp_us = (i64::from(i32::from_be_bytes(word(8))) << 32)
                | i64::from(u32::from_be_bytes(word(12)));
            let channel_len = i32::from_be_bytes(word(16));
            let data_len = i32::from_be_bytes(word(20));
            if !(1..=MAX_LOG_CHANNEL_LEN as i32).contains(&channel_len) || data_len < 0 {
                // A false sync word: rescan from the byte after its first byte.
                self.unread(&header);
                self.unread(&window[1..]);
                self.skipped += 1;
                continue;
            }
            let mut channel = vec![0u8; channel_len as usize];
            if self.fill(&mut channel)? != Fill::Full {
                return Err(self.truncated(event_start));
            }
            let want = data_len as usize;
            let from_pushback = want.min(self.pushback.len());
            let mut data: Vec<u8> = self.pushback.drain(..from_pushback).collect();
            // Grows as bytes arrive, so a corrupt huge length cannot allocate up front.
            (&mut self.r)
                .take((want - from_pushback) as u64)
                .read_to_end(&mut data)
                .map_err(|e| self.io(e))?;
            self.offset += data.len() as u64;
            if data.len() < want {
                return Err(self.truncated(event_start));
            }
            return Ok(Some(LogEvent {
                event_number,
                timestamp_us,
                channel: String::from_utf8_lossy(&channel).into_owned(),
                data,
            }));
        }
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<LogEvent, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_event().transpose()
    }
}

fn check_log_channel(path: &str, channel: &str) -> Result<(), LogError> {
    let reason = if channel.is_empty() {
        Some("empty")
    } else if channel.len() > crate::transport::MAX_CHANNEL_LEN {
        Some("longer than LCM's 63 bytes")
    } else if channel.as_bytes().contains(&0) {
        Some("contains a NUL byte")
    } else {
        None
    };
    match reason {
        Some(reason) => Err(LogError::InvalidChannel {
            path: path.to_string(),
            channel: channel.to_string(),
            reason,
        }),
        None => Ok(()),
    }
}

/// Writes events to any byte stream, numbering them from 0 as lcm-logger does.
pub struct EventWriter<W: Write> {
    w: W,
    path: String,
    next_event_number: i64,
}

impl<W: Write> EventWriter<W> {
    /// A writer whose errors name the stream `name`.
    pub fn new(w: W, name: String) -> Self {
        EventWriter {
            w,
            path: name,
            next_event_number: 0,
        }
    }

    /// Writes one event; returns its event number.
    pub fn write_event(
        &mut self,
        timestamp_us: i64,
        channel: &str,
        data: &[u8],
    ) -> Result<i64, LogError> {
        check_log_channel(&self.path, channel)?;
        let data_len = i32::try_from(data.len()).map_err(|_| LogError::DataTooLarge {
            path: self.path.clone(),
            len: data.len(),
        })?;
        let n = self.next_event_number;
        let mut header = [0u8; 28];
        header[0..4].copy_from_slice(&SYNC_WORD.to_be_bytes());
        header[4..12].copy_from_slice(&n.to_be_bytes());
        header[12..20].copy_from_slice(&timestamp_us.to_be_bytes());
        header[20..24].copy_from_slice(&(channel.len() as i32).to_be_bytes());
        header[24..28].copy_from_slice(&data_len.to_be_bytes());
        let path = self.path.clone();
        let io = |source| LogError::Io {
            path: path.clone(),
            source,
        };
        self.w.write_all(&header).map_err(io)?;
        self.w.write_all(channel.as_bytes()).map_err(io)?;
        self.w.write_all(data).map_err(io)?;
        self.next_event_number += 1;
        Ok(n)
    }

    /// Encodes `msg` and writes it as one event.
    pub fn write_message<T: LcmMessage>(
        &mut self,
        timestamp_us: i64,
        channel: &str,
        msg: &T,
    ) -> Result<i64, LogError> {
        let data = msg.encode_to_vec().map_err(|source| LogError::Encode {
            path: self.path.clone(),
            source,
        })?;
        self.write_event(timestamp_us, channel, &data)
    }

    /// Flushes and returns the stream.
    pub fn into_inner(mut self) -> Result<W, LogError> {
        self.w.flush().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.w)
    }
}

/// A log file written atomically: events go to `PATH.tmp`, [`LogWriter::finish`] renames it to
/// `PATH`. Dropped without `finish`, the temporary file is removed.
pub struct LogWriter {
    inner: Option<EventWriter<BufWriter<File>>>,
    tmp: PathBuf,
    path: PathBuf,
}

impl LogWriter {
    /// Starts `path` (its parent directory must exist).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref().to_path_buf();
        let mut tmp = path.clone().into_os_string();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        let f = File::create(&tmp).map_err(|source| LogError::Io {
            path: tmp.display().to_string(),
            source,
        })?;
        Ok(LogWriter {
            inner: Some(EventWriter::new(
                BufWriter::new(f),
                path.display().to_string(),
            )),
            tmp,
            path,
        })
    }

    fn writer(&mut self) -> Result<&mut EventWriter<BufWriter<File>>, LogError> {
        // `inner` is only taken by `finish` and `drop`, which consume `self`.
        let path = self.path.display().to_string();
        self.inner.as_mut().ok_or_else(|| LogError::Io {
            path,
            source: io::Error::other("log writer already finished"),
        })
    }

    /// Writes one event; returns its event number.
    pub fn write_event(
        &mut self,
        timestamp_us: i64,
        channel: &str,
        data: &[u8],
    ) -> Result<i64, LogError> {
        self.writer()?.write_event(timestamp_us, channel, data)
    }

    /// Encodes `msg` and writes it as one event.
    pub fn write_message<T: LcmMessage>(
        &mut self,
        timestamp_us: i64,
        channel: &str,
        msg: &T,
    ) -> Result<i64, LogError> {
        self.writer()?.write_message(timestamp_us, channel, msg)
    }

    /// Flushes, syncs and renames the temporary file into place; returns the final path.
    pub fn finish(mut self) -> Result<PathBuf, LogError> {
        let io = |p: &Path, source| LogError::Io {
            path: p.display().to_string(),
            source,
        };
        let Some(w) = self.inner.take() else {
            return Ok(self.path.clone());
        };
        let buf = w.into_inner()?;
        let f = buf
            .into_inner()
            .map_err(|e| io(&self.tmp, e.into_error()))?;
        f.sync_all().map_err(|e| io(&self.tmp, e))?;
        drop(f);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| io(&self.path, e))?;
        Ok(self.path.clone())
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        if self.inner.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
