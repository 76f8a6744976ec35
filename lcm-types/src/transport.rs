//! A safe, single-threaded wrapper of liblcm 1.3.1 (`lcm_t`): typed publish and subscribe with Rust
//! closures, `handle` with a timeout, the file descriptor for poll loops, queue capacity.
//!
//! It guards the 1.3.1 pitfalls: subscribing, unsubscribing or handling from inside a handler is
//! refused with an error (1.3.1 corrupts memory on unsubscribe there); a `-1` descriptor never
//! reaches `lcm_handle_timeout` (which aborts the process then); a panicking handler is caught at
//! the C boundary and returned as an error from `handle`.
//!
//! `Lcm` is neither `Send` nor `Sync`: create it on the thread that handles it. Methods take `&self`
//! so an `Rc<Lcm>` can be captured by handlers that publish.

use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::os::fd::RawFd;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr::NonNull;
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use thiserror::Error;

use crate::sys;
use crate::{DecodeError, EncodeError, LcmMessage};

/// LCM's built-in default URL (used when neither a URL nor `LCM_DEFAULT_URL` is given).
pub const LCM_BUILTIN_DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";
/// Longest channel name LCM accepts, in bytes.
pub const MAX_CHANNEL_LEN: usize = 63;
/// Receivers drop messages larger than this.
pub const MAX_MESSAGE_LEN: usize = 1 << 28;

/// What to check when `lcm_create` fails.
pub const ROUTE_HINT: &str = "check that the URL is valid and, for udpm, that a multicast route \
exists: `ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo` (as root, inside a network \
namespace such as `unshare --net`, so that nothing leaves the host)";

/// Errors of the transport.
#[derive(Debug, Error)]
pub enum LcmError {
    /// `lcm_create` returned NULL.
    #[error("cannot create LCM instance for {url}: {hint}")]
    Create { url: String, hint: &'static str },
    /// The URL contains a NUL byte.
    #[error("LCM URL {url:?} contains a NUL byte")]
    InvalidUrl { url: String },
    /// A channel name LCM cannot carry.
    #[error("invalid LCM channel {channel:?}: {reason}")]
    InvalidChannel {
        channel: String,
        reason: &'static str,
    },
    /// The message could not be encoded.
    #[error("channel {channel}: {source}")]
    Encode {
        channel: String,
        source: EncodeError,
    },
    /// The message is too large for LCM receivers.
    #[error("channel {channel}: message of {len} bytes exceeds LCM's limit of {MAX_MESSAGE_LEN}")]
    MessageTooLarge { channel: String, len: usize },
    /// `lcm_publish` failed.
    #[error("channel {channel}: lcm_publish failed (is the network/multicast route up?)")]
    PublishFailed { channel: String },
    /// `lcm_subscribe` failed.
    #[error("channel {channel}: lcm_subscribe failed")]
    SubscribeFailed { channel: String },
    /// The provider has no descriptor (for example `tcpq://` without a server).
    #[error("LCM instance {url} has no file descriptor (provider not connected); refusing to wait on it")]
    NoFileDescriptor { url: String },
    /// `lcm_handle` or `lcm_handle_timeout` reported an error.
    #[error("LCM instance {url}: lcm_handle failed")]
    HandleFailed { url: String },
    /// A handler panicked; the panic was caught at the C boundary.
    #[error("handler for channel {channel} panicked: {message}")]
    HandlerPanicked { channel: String, message: String },
    /// An operation that liblcm 1.3.1 does not allow inside a message handler.
    #[error("cannot {op} inside an LCM message handler (liblcm 1.3.1 forbids it); do it after handle() returns")]
    InHandler { op: &'static str },
    /// The subscription was already removed or belongs to another instance.
    #[error("subscription to {channel} is not active on this LCM instance")]
    UnknownSubscription { channel: String },
    /// `lcm_subscription_set_queue_capacity` failed.
    #[error("channel {channel}: cannot set queue capacity {capacity}")]
    QueueCapacity { channel: String, capacity: usize },
}

/// Receive metadata passed to handlers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecvInfo {
    /// Receive time, microseconds since the epoch (liblcm's `recv_utime`).
    pub recv_utime: i64,
}

/// Counters of one subscription, shared with its handle.
#[derive(Debug, Default)]
struct SubStats {
    received: Cell<u64>,
    decode_errors: Cell<u64>,
    last_decode_error: RefCell<Option<DecodeError>>,
}

/// A subscription handle returned by [`Lcm::subscribe`] and [`Lcm::subscribe_raw`]. Dropping it
/// does not unsubscribe (as in C); use [`Lcm::unsubscribe`].
#[derive(Debug)]
pub struct Subscription {
    id: u64,
    lcm_id: usize,
    channel: String,
    stats: Rc<SubStats>,
}

impl Subscription {
    /// The channel regex subscribed to.
    pub fn channel(&self) -> &str {
        &self.channel
    }
    /// Messages delivered to this subscription (decoded or not).
    pub fn received(&self) -> u64 {
        self.stats.received.get()
    }
    /// Messages a typed subscription could not decode (wrong type, truncated...); they were dropped.
    pub fn decode_errors(&self) -> u64 {
        self.stats.decode_errors.get()
    }
    /// The most recent decode error, if any.
    pub fn last_decode_error(&self) -> Option<DecodeError> {
        self.stats.last_decode_error.borrow().clone()
    }
}

#[derive(Default)]
struct Shared {
    in_handler: Cell<bool>,
    panic: RefCell<Option<(String, String)>>,
}

type RawHandler = Box<dyn FnMut(&str, &[u8], RecvInfo)>;

struct SubState {
    shared: Rc<Shared>,
    stats: Rc<SubStats>,
    callback: RefCell<RawHandler>,
}

struct SubEntry {
    raw: *mut sys::lcm_subscription_t,
    // Owned here so its address, given to C as user data, stays valid until unsubscribe/destroy.
    _state: Box<SubState>,
}

/// An LCM instance (`lcm_t`).
pub struct Lcm {
    raw: NonNull<sys::lcm_t>,
    // Process-unique, so a subscription of a dropped instance never matches a new one.
    instance: usize,
    url: String,
    shared: Rc<Shared>,
    subs: RefCell<HashMap<u64, SubEntry>>,
    next_id: Cell<u64>,
    scratch: RefCell<Vec<u8>>,
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_string()
    }
}

unsafe extern "C" fn trampoline(
    rbuf: *const sys::lcm_recv_buf_t,
    channel: *const c_char,
    user: *mut c_void,
) {
    if user.is_null() || rbuf.is_null() || channel.is_null() {
        return;
    }
    // SAFETY: `user` is the `SubState` boxed in the subscription entry, alive while subscribed;
    // liblcm calls handlers only from `lcm_handle*` on this thread.
    let state = unsafe { &*(user as *const SubState) };
    let mut channel_name = String::new();
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: liblcm passes a valid receive buffer and NUL-terminated channel for this call.
        let (rb, ch) = unsafe { (&*rbuf, CStr::from_ptr(channel)) };
        channel_name = ch.to_string_lossy().into_owned();
        let data: &[u8] = if rb.data.is_null() || rb.data_size == 0 {
            &[]
        } else {
            // SAFETY: `data` points to `data_size` bytes valid during the call.
            unsafe { std::slice::from_raw_parts(rb.data as *const u8, rb.data_size as usize) }
        };
        state.stats.received.set(state.stats.received.get() + 1);
        let info = RecvInfo {
            recv_utime: rb.recv_utime,
        };
        if let Ok(mut cb) = state.callback.try_borrow_mut() {
            (cb)(&channel_name, data, info);
        }
    }));
    if let Err(payload) = result {
        let message = catch_unwind(AssertUnwindSafe(|| panic_message(payload.as_ref())))
            .unwrap_or_else(|_| "panic while formatting a panic".to_string());
        if let Ok(mut slot) = state.shared.panic.try_borrow_mut() {
            if slot.is_none() {
                *slot = Some((channel_name, message));
            }
        }
        // The payload's destructor could panic too; never let that unwind into C.
        let _ = catch_unwind(AssertUnwindSafe(move || drop(payload)));
    }
}

fn check_channel(channel: &str) -> Result<CString, LcmError> {
    let err = |reason| LcmError::InvalidChannel {
        channel: channel.to_string(),
        reason,
    };
    if channel.is_empty() {
        return Err(err("empty"));
    }
    if channel.len() > MAX_CHANNEL_LEN {
        return Err(err("longer than 63 bytes"));
    }
    CString::new(channel).map_err(|_| err("contains a NUL byte"))
}

/// The URL liblcm will use for `url` (resolving `None`/`""` as C does).
pub fn effective_url(url: Option<&str>) -> String {
    match url {
        Some(u) if !u.is_empty() => u.to_string(),
        _ => match std::env::var("LCM_DEFAULT_URL") {
            Ok(u) if !u.is_empty() => u,
            _ => LCM_BUILTIN_DEFAULT_URL.to_string(),
        },
    }
}

impl Lcm {
    /// Creates an instance. `None` or `""` means `LCM_DEFAULT_URL` or LCM's default, as in C.
    pub fn new(url: Option<&str>) -> Result<Lcm, LcmError> {
        let shown = effective_url(url);
        let c_url = match url {
            Some(u) if !u.is_empty() => {
                Some(CString::new(u).map_err(|_| LcmError::InvalidUrl { url: u.to_string() })?)
            }
            _ => None,
        };
        let ptr = c_url.as_ref().map_or(std::ptr::null(), |c| c.as_ptr());
        // SAFETY: `ptr` is NULL or a valid C string for the duration of the call.
        let raw = unsafe { sys::lcm_create(ptr) };
        let raw = NonNull::new(raw).ok_or(LcmError::Create {
            url: shown.clone(),
            hint: ROUTE_HINT,
        })?;
        static NEXT_INSTANCE: AtomicUsize = AtomicUsize::new(1);
        Ok(Lcm {
            raw,
            instance: NEXT_INSTANCE.fetch_add(1, Ordering::Relaxed),
            url: shown,
            shared: Rc::new(Shared::default()),
            subs: RefCell::new(HashMap::new()),
            next_id: Cell::new(1),
            scratch: RefCell::new(Vec::new()),
        })
    }

    /// The URL this instance was created with (after resolving the default).
    pub fn url(&self) -> &str {
        &self.url
    }

    fn id(&self) -> usize {
        self.instance
    }

    /// Publishes raw bytes (an encoded message) on `channel`.
    pub fn publish_raw(&self, channel: &str, data: &[u8]) -> Result<(), LcmError> {
        let c = check_channel(channel)?;
        if data.len() > MAX_MESSAGE_LEN {
            return Err(LcmError::MessageTooLarge {
                channel: channel.to_string(),
                len: data.len(),
            });
        }
        // SAFETY: valid instance, C string and buffer; liblcm copies the data.
        let rc = unsafe {
            sys::lcm_publish(
                self.raw.as_ptr(),
                c.as_ptr(),
                data.as_ptr() as *const c_void,
                data.len() as _,
            )
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(LcmError::PublishFailed {
                channel: channel.to_string(),
            })
        }
    }

    /// Encodes and publishes a message (reusing an internal buffer).
    pub fn publish<T: LcmMessage>(&self, channel: &str, msg: &T) -> Result<(), LcmError> {
        check_channel(channel)?;
        let Ok(mut buf) = self.scratch.try_borrow_mut() else {
            let v = msg.encode_to_vec().map_err(|source| LcmError::Encode {
                channel: channel.to_string(),
                source,
            })?;
            return self.publish_raw(channel, &v);
        };
        buf.resize(msg.encoded_len(), 0);
        let n = msg.encode(&mut buf).map_err(|source| LcmError::Encode {
            channel: channel.to_string(),
            source,
        })?;
        self.publish_raw(channel, &buf[..n])
    }

    fn subscribe_inner(
        &self,
        channel_regex: &str,
        stats: Rc<SubStats>,
        callback: RawHandler,
    ) -> Result<Subscription, LcmError> {
        if self.shared.in_handler.get() {
            return Err(LcmError::InHandler { op: "subscribe" });
        }
        let c = CString::new(channel_regex).map_err(|_| LcmError::InvalidChannel {
            channel: channel_regex.to_string(),
            reason: "contains a NUL byte",
        })?;
        if channel_regex.is_empty() {
            return Err(LcmError::InvalidChannel {
                channel: String::new(),
                reason: "empty",
            });
        }
        let state = Box::new(SubState {
            shared: Rc::clone(&self.shared),
            stats: Rc::clone(&stats),
            callback: RefCell::new(callback),
        });
        let user = &*state as *const SubState as *mut c_void;
        // SAFETY: valid instance and C string; `user` outlives the C subscription (see SubEntry).
        let raw =
            unsafe { sys::lcm_subscribe(self.raw.as_ptr(), c.as_ptr(), Some(trampoline), user) };
        if raw.is_null() {
            return Err(LcmError::SubscribeFailed {
                channel: channel_regex.to_string(),
            });
        }
        let id = self.next_id.get();
        self.next_id.set(id + 1);
        self.subs
            .borrow_mut()
            .insert(id, SubEntry { raw, _state: state });
        Ok(Subscription {
            id,
            lcm_id: self.id(),
            channel: channel_regex.to_string(),
            stats,
        })
    }

    /// Subscribes a closure to raw bytes on channels matching `channel_regex` (anchored at both ends).
    pub fn subscribe_raw<F>(
        &self,
        channel_regex: &str,
        handler: F,
    ) -> Result<Subscription, LcmError>
    where
        F: FnMut(&str, &[u8], RecvInfo) + 'static,
    {
        self.subscribe_inner(channel_regex, Rc::default(), Box::new(handler))
    }

    /// Subscribes a closure to decoded messages of type `T`. Messages that fail to decode are
    /// dropped and counted ([`Subscription::decode_errors`]), never passed on or panicking.
    pub fn subscribe<T, F>(
        &self,
        channel_regex: &str,
        mut handler: F,
    ) -> Result<Subscription, LcmError>
    where
        T: LcmMessage,
        F: FnMut(&str, T, RecvInfo) + 'static,
    {
        let stats: Rc<SubStats> = Rc::default();
        let st = Rc::clone(&stats);
        let cb = move |ch: &str, data: &[u8], info: RecvInfo| match T::decode(data) {
            Ok(msg) => handler(ch, msg, info),
            Err(e) => {
                st.decode_errors.set(st.decode_errors.get() + 1);
                if let Ok(mut last) = st.last_decode_error.try_borrow_mut() {
                    *last = Some(e);
                }
            }
        };
        self.subscribe_inner(channel_regex, stats, Box::new(cb))
    }

    /// Removes a subscription. Refused inside a handler (liblcm 1.3.1 corrupts memory there).
    pub fn unsubscribe(&self, sub: &Subscription) -> Result<(), LcmError> {
        if self.shared.in_handler.get() {
            return Err(LcmError::InHandler { op: "unsubscribe" });
        }
        let unknown = || LcmError::UnknownSubscription {
            channel: sub.channel.clone(),
        };
        if sub.lcm_id != self.id() {
            return Err(unknown());
        }
        let entry = self.subs.borrow_mut().remove(&sub.id).ok_or_else(unknown)?;
        // SAFETY: `entry.raw` came from lcm_subscribe on this instance and was not removed yet.
        unsafe { sys::lcm_unsubscribe(self.raw.as_ptr(), entry.raw) };
        drop(entry);
        Ok(())
    }

    /// Sets how many messages liblcm queues for `sub` before dropping (default 30).
    pub fn set_queue_capacity(&self, sub: &Subscription, capacity: usize) -> Result<(), LcmError> {
        let err = || LcmError::QueueCapacity {
            channel: sub.channel.clone(),
            capacity,
        };
        let n = c_int::try_from(capacity).map_err(|_| err())?;
        let subs = self.subs.borrow();
        let entry = subs
            .get(&sub.id)
            .filter(|_| sub.lcm_id == self.id())
            .ok_or_else(|| LcmError::UnknownSubscription {
                channel: sub.channel.clone(),
            })?;
        // SAFETY: valid subscription of this instance.
        let rc = unsafe { sys::lcm_subscription_set_queue_capacity(entry.raw, n) };
        if rc == 0 {
            Ok(())
        } else {
            Err(err())
        }
    }

    /// The descriptor that becomes readable when a message is waiting (for poll/select loops).
    pub fn fileno(&self) -> Result<RawFd, LcmError> {
        // SAFETY: valid instance.
        let fd = unsafe { sys::lcm_get_fileno(self.raw.as_ptr()) };
        if fd < 0 {
            Err(LcmError::NoFileDescriptor {
                url: self.url.clone(),
            })
        } else {
            Ok(fd)
        }
    }

    fn run_handle(&self, f: impl FnOnce() -> c_int) -> Result<c_int, LcmError> {
        if self.shared.in_handler.get() {
            return Err(LcmError::InHandler { op: "handle" });
        }
        self.fileno()?;
        self.shared.in_handler.set(true);
        let rc = f();
        self.shared.in_handler.set(false);
        if let Some((channel, message)) = self.shared.panic.borrow_mut().take() {
            return Err(LcmError::HandlerPanicked { channel, message });
        }
        if rc < 0 {
            return Err(LcmError::HandleFailed {
                url: self.url.clone(),
            });
        }
        Ok(rc)
    }

    /// Blocks until one message has been dispatched to its handlers.
    pub fn handle(&self) -> Result<(), LcmError> {
        // SAFETY: valid instance; reentrancy is refused above.
        self.run_handle(|| unsafe { sys::lcm_handle(self.raw.as_ptr()) })
            .map(|_| ())
    }

    /// Waits at most `timeout` (rounded up to whole milliseconds) for one message; returns whether
    /// one was handled.
    pub fn handle_timeout(&self, timeout: Duration) -> Result<bool, LcmError> {
        let ms = timeout.as_micros().div_ceil(1000).min(c_int::MAX as u128) as c_int;
        // SAFETY: valid instance with a valid descriptor (checked in run_handle).
        self.run_handle(|| unsafe { sys::lcm_handle_timeout(self.raw.as_ptr(), ms) })
            .map(|rc| rc > 0)
    }
}

impl Drop for Lcm {
    fn drop(&mut self) {
        // SAFETY: the instance is valid and destroyed once; subscription states are dropped after.
        unsafe { sys::lcm_destroy(self.raw.as_ptr()) };
        self.subs.borrow_mut().clear();
    }
}

impl std::fmt::Debug for Lcm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lcm")
            .field("url", &self.url)
            .field("subscriptions", &self.subs.borrow().len())
            .finish()
    }
}
