//! LCM log files: the Rust reader and writer against each other, against corrupt input, and
//! against liblcm's own log code (the `file://` provider, which lcm-logger and lcm-logplayer use).
//! The tests with the real lcm-logger / lcm-logplayer over udpm are in tests/udpm.rs.

use std::cell::RefCell;
use std::io::Cursor;
use std::rc::Rc;
use std::time::Duration;

use cheetah_lcm::log::{EventWriter, LogError, LogReader, LogWriter, SYNC_WORD};
use cheetah_lcm::wire::{Sample, SampleRng};
use cheetah_lcm::*;

/// (timestamp, channel, data) of one event.
type Ev = (i64, String, Vec<u8>);

fn events(n: usize) -> Vec<Ev> {
    let mut rng = SampleRng::new(11);
    (0..n)
        .map(|i| {
            let m = JumpStatusLcmt::sample(&mut rng);
            (
                1_700_000_000_000_000 + i as i64 * 2000,
                format!("ch{}", i % 3),
                m.encode_to_vec().unwrap(),
            )
        })
        .collect()
}

fn write_stream(evs: &[Ev]) -> Vec<u8> {
    let mut w = EventWriter::new(Vec::new(), "<mem>".into());
    for (i, (t, c, d)) in evs.iter().enumerate() {
        assert_eq!(w.write_event(*t, c, d).unwrap(), i as i64);
    }
    w.into_inner().unwrap()
}

fn read_all(bytes: &[u8]) -> (Vec<Ev>, Option<LogError>, u64) {
    let mut r = LogReader::new(Cursor::new(bytes));
    let mut out = Vec::new();
    let mut err = None;
    loop {
        match r.next_event() {
            Ok(Some(e)) => out.push((e.timestamp_us, e.channel, e.data)),
            Ok(None) => break,
            Err(e) => {
                err = Some(e);
                assert!(r.next_event().unwrap().is_none(), "EOF after an error");
                break;
            }
        }
    }
    (out, err, r.skipped_bytes())
}

#[test]
fn write_then_read_and_the_layout_is_lcm_s() {
    let evs = events(20);
    let bytes = write_stream(&evs);
    // First event header, by hand: sync, event number 0, timestamp, channel length, data length.
    assert_eq!(&bytes[0..4], &SYNC_WORD.to_be_bytes());
    assert_eq!(&bytes[4..12], &0i64.to_be_bytes());
    assert_eq!(&bytes[12..20], &evs[0].0.to_be_bytes());
    assert_eq!(&bytes[20..24], &3i32.to_be_bytes());
    assert_eq!(&bytes[24..28], &(evs[0].2.len() as i32).to_be_bytes());
    assert_eq!(&bytes[28..31], b"ch0");
    let (got, err, skipped) = read_all(&bytes);
    assert!(err.is_none());
    assert_eq!(skipped, 0);
    assert_eq!(got, evs);
}

#[test]
fn reader_resyncs_over_garbage_and_false_sync_words() {
    let evs = events(6);
    let one: Vec<Vec<u8>> = evs
        .iter()
        .map(|e| write_stream(std::slice::from_ref(e)))
        .collect();
    let mut bytes = b"garbage!".to_vec();
    bytes.extend_from_slice(&one[0]);
    // A false sync word whose channel length is 0, then one with 5000, then a real event.
    bytes.extend_from_slice(&SYNC_WORD.to_be_bytes());
    bytes.extend_from_slice(&[0u8; 16]);
    bytes.extend_from_slice(&0i32.to_be_bytes());
    bytes.extend_from_slice(&4i32.to_be_bytes());
    bytes.extend_from_slice(&one[1]);
    bytes.extend_from_slice(&SYNC_WORD.to_be_bytes());
    bytes.extend_from_slice(&[0u8; 16]);
    bytes.extend_from_slice(&5000i32.to_be_bytes());
    bytes.extend_from_slice(&one[2]);
    // Corrupt the middle of an event: the reader recovers at the next sync word.
    let mut broken = one[3].clone();
    broken[24..28].copy_from_slice(&(-1i32).to_be_bytes());
    bytes.extend_from_slice(&broken);
    bytes.extend_from_slice(&one[4]);
    let (got, err, skipped) = read_all(&bytes);
    assert!(err.is_none(), "{err:?}");
    let want: Vec<_> = [0, 1, 2, 4].iter().map(|&i| evs[i].clone()).collect();
    assert_eq!(got, want);
    assert!(skipped >= 8 + 24 * 2 + one[3].len() as u64, "{skipped}");
}

#[test]
fn truncated_tail_is_a_typed_error_then_eof() {
    let evs = events(3);
    let bytes = write_stream(&evs);
    let last_start = write_stream(&evs[..2]).len();
    for cut in [
        last_start + 2,
        last_start + 10,
        last_start + 30,
        bytes.len() - 1,
    ] {
        let (got, err, _) = read_all(&bytes[..cut]);
        assert_eq!(got, evs[..2].to_vec(), "cut {cut}");
        match err {
            Some(LogError::Truncated { offset, .. }) => assert_eq!(offset, last_start as u64),
            other => panic!("cut {cut}: {other:?}"),
        }
    }
    // Random bytes never panic the reader.
    let mut rng = SampleRng::new(5);
    for _ in 0..2000 {
        let mut b: Vec<u8> = (0..rng.below(300)).map(|_| rng.next_u64() as u8).collect();
        if b.len() > 8 && rng.below(2) == 0 {
            b[..4].copy_from_slice(&SYNC_WORD.to_be_bytes());
        }
        let _ = read_all(&b);
    }
}

#[test]
fn file_writer_is_atomic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.lcmlog");
    let mut w = LogWriter::create(&path).unwrap();
    w.write_message(1, "jump_status", &JumpStatusLcmt::default())
        .unwrap();
    assert!(!path.exists(), "nothing at the final path before finish");
    assert!(dir.path().join("x.lcmlog.tmp").exists());
    assert_eq!(w.finish().unwrap(), path);
    assert!(path.exists() && !dir.path().join("x.lcmlog.tmp").exists());
    let evs: Vec<_> = LogReader::open(&path)
        .unwrap()
        .map(|e| e.unwrap())
        .collect();
    assert_eq!(evs.len(), 1);
    assert_eq!(
        evs[0].decode::<JumpStatusLcmt>().unwrap(),
        JumpStatusLcmt::default()
    );
    // Dropped unfinished: no file, no temp.
    let p2 = dir.path().join("y.lcmlog");
    let mut w = LogWriter::create(&p2).unwrap();
    w.write_event(1, "a", b"1").unwrap();
    drop(w);
    assert!(!p2.exists() && !dir.path().join("y.lcmlog.tmp").exists());
    // Bad channels are refused.
    let mut w = LogWriter::create(&p2).unwrap();
    assert!(matches!(
        w.write_event(1, "", b""),
        Err(LogError::InvalidChannel { .. })
    ));
    assert!(matches!(
        w.write_event(1, &"x".repeat(64), b""),
        Err(LogError::InvalidChannel { .. })
    ));
}

#[test]
fn liblcm_reads_a_rust_log_and_rust_reads_a_liblcm_log() {
    let dir = tempfile::tempdir().unwrap();
    // Rust writes, liblcm's file provider plays it back (speed 0: as fast as possible).
    let ours = dir.path().join("rust.lcmlog");
    let mut rng = SampleRng::new(21);
    let sent: Vec<LegControlCommandLcmt> = (0..25)
        .map(|_| LegControlCommandLcmt::sample(&mut rng))
        .collect();
    let mut w = LogWriter::create(&ours).unwrap();
    for (i, m) in sent.iter().enumerate() {
        w.write_message(1_000_000 + i as i64 * 2000, "leg_control_command", m)
            .unwrap();
    }
    w.finish().unwrap();
    let lcm = Lcm::new(Some(&format!("file://{}?mode=r&speed=0", ours.display()))).unwrap();
    let got = Rc::new(RefCell::new(Vec::new()));
    let g = Rc::clone(&got);
    lcm.subscribe(
        "leg_control_command",
        move |_: &str, m: LegControlCommandLcmt, info| g.borrow_mut().push((m, info.recv_utime)),
    )
    .unwrap();
    while got.borrow().len() < sent.len() {
        if !lcm.handle_timeout(Duration::from_secs(2)).unwrap() {
            break;
        }
    }
    let got = got.borrow();
    assert_eq!(got.iter().map(|g| g.0.clone()).collect::<Vec<_>>(), sent);
    // liblcm 1.3.1's file provider stamps playback time, not the logged time.
    assert!(got.iter().all(|g| g.1 > 0));
    drop(lcm);

    // liblcm writes (file provider in write mode), Rust reads.
    let theirs = dir.path().join("liblcm.lcmlog");
    {
        let lcm = Lcm::new(Some(&format!("file://{}?mode=w", theirs.display()))).unwrap();
        for m in &sent {
            lcm.publish("leg_control_command", m).unwrap();
        }
        lcm.publish("jump_status", &JumpStatusLcmt::default())
            .unwrap();
    }
    let evs: Vec<_> = LogReader::open(&theirs)
        .unwrap()
        .map(|e| e.unwrap())
        .collect();
    assert_eq!(evs.len(), sent.len() + 1);
    for (i, (e, m)) in evs.iter().zip(&sent).enumerate() {
        assert_eq!(e.event_number, i as i64);
        assert_eq!(e.channel, "leg_control_command");
        assert_eq!(&e.decode::<LegControlCommandLcmt>().unwrap(), m);
    }
    assert_eq!(evs[sent.len()].channel, "jump_status");
}
