//! The decoder never panics and is back in sync after any garbage (issue 11).

use airloop_wire::{Decoder, MAX_FRAME, MAX_SENSORS, Message, Sample, encode};
use proptest::prelude::*;

fn frame(msg: &Message) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME];
    let n = encode(msg, &mut out).expect("fits");
    out[..n].to_vec()
}

fn sample(seq: u32, p: &[f64]) -> Message {
    Message::Sample(Sample::new(seq, seq as f64 * 1e-3, p).unwrap())
}

/// Feeds `bytes`, returns the good messages and the count of errors reported.
fn feed(d: &mut Decoder, bytes: &[u8]) -> (Vec<Message>, u32) {
    let mut good = Vec::new();
    let mut bad = 0;
    for &b in bytes {
        match d.push(b) {
            Some(Ok(m)) => good.push(m),
            Some(Err(_)) => bad += 1,
            None => {}
        }
    }
    (good, bad)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_a_zero_resynchronises(
        garbage in proptest::collection::vec(any::<u8>(), 0..2000),
        seq in any::<u32>(),
        p in proptest::collection::vec(-1e6f64..1e6, 0..=MAX_SENSORS),
    ) {
        let mut d = Decoder::new();
        let (_, bad) = feed(&mut d, &garbage);
        prop_assert_eq!(bad, d.bad_frames());
        // One 0x00 ends whatever the garbage left half-read; the next frame is whole.
        let msg = sample(seq, &p);
        let mut tail = vec![0u8];
        tail.extend(frame(&msg));
        let (good, _) = feed(&mut d, &tail);
        prop_assert_eq!(good.last(), Some(&msg));
    }

    #[test]
    fn truncated_and_corrupted_frames_are_dropped_and_counted(
        seq in any::<u32>(),
        cut in 1usize..40,
        flip_at in 0usize..200,
        flip in 1u8..=255,
    ) {
        let msg = sample(seq, &[1.2e5, 1.0e5, 2.3e5]);
        let whole = frame(&msg);
        let mut d = Decoder::new();
        // A frame cut short, ended by the next frame's delimiter: one bad frame.
        let cut = cut.min(whole.len() - 2);
        let mut truncated = whole[..cut].to_vec();
        truncated.push(0);
        let (good, bad) = feed(&mut d, &truncated);
        prop_assert!(good.is_empty());
        prop_assert_eq!(bad, 1);
        // One byte changed: a frame the decoder reports (or its pieces, if the byte became a
        // delimiter), never the message sent.
        let mut bent = whole.clone();
        let i = flip_at % (whole.len() - 1);
        bent[i] ^= flip;
        let mut results = 0;
        for &b in &bent {
            if let Some(r) = d.push(b) {
                results += 1;
                prop_assert_ne!(r, Ok(msg.clone()));
            }
        }
        // An empty piece (a delimiter next to another) is no frame.
        let pieces = bent.split(|&b| b == 0).filter(|p| !p.is_empty()).count();
        prop_assert_eq!(results, pieces);
        prop_assert!(pieces >= 1);
        // And the next whole frame is read.
        let (good, _) = feed(&mut d, &whole);
        prop_assert_eq!(good, vec![msg]);
        // (A CRC-16 passes a scrambled frame with odds 2^-16, so "bad" is not asserted here.)
        prop_assert!(d.bad_frames() >= 1);
    }

    #[test]
    fn every_message_round_trips(seq in any::<u32>(), valves in any::<u16>(), pump in any::<bool>()) {
        for msg in [
            Message::Commands(airloop_wire::Commands { seq, valves, pump }),
            Message::Heartbeat { seq },
        ] {
            let f = frame(&msg);
            let mut d = Decoder::new();
            let (good, bad) = feed(&mut d, &f);
            prop_assert_eq!(good, vec![msg]);
            prop_assert_eq!(bad, 0);
        }
    }
}

#[test]
fn an_overlong_frame_is_one_bad_frame() {
    let mut d = Decoder::new();
    let mut bytes = vec![1u8; 3 * MAX_FRAME];
    bytes.push(0);
    bytes.extend(frame(&Message::Heartbeat { seq: 1 }));
    let (good, bad) = feed(&mut d, &bytes);
    assert_eq!(bad, 1);
    assert_eq!(good, vec![Message::Heartbeat { seq: 1 }]);
}

#[test]
fn a_sample_carries_only_its_pressures() {
    // 3 sensors: variant 1 + seq 1 + t 8 + count 1 + 3 × 8, with version, CRC and COBS.
    let f = frame(&sample(5, &[1.0e5, 1.1e5, 2.2e5]));
    assert!(f.len() <= 1 + 1 + 8 + 1 + 24 + 1 + 2 + 2 + 1, "{} bytes", f.len());
    let nine = [1e5; MAX_SENSORS + 1];
    assert!(Sample::new(0, 0.0, &nine).is_none());
}

/// The worst-case frame sizes docs/hardware.md gives (the line budget at 1 kHz).
#[test]
fn worst_case_frame_sizes() {
    let p = [1.5e5; 3];
    let worst_sample = frame(&Message::Sample(Sample::new(u32::MAX, 59.999, &p).unwrap()));
    assert!(worst_sample.len() <= 20 + 8 * 3, "sample {}", worst_sample.len());
    let c = frame(&Message::Commands(airloop_wire::Commands {
        seq: u32::MAX,
        valves: u16::MAX,
        pump: true,
    }));
    assert!(c.len() <= 15, "commands {}", c.len());
    let s = frame(&Message::Status(airloop_wire::Status {
        seq: u32::MAX,
        phase: u16::MAX,
        cycles: u32::MAX,
        cycle_start_s: 1.0,
        stall: Some((u16::MAX, 1.0)),
        bad_frames: u32::MAX,
        failsafes: u32::MAX,
        flags: 0xFF,
        update_max_ticks: u32::MAX,
    }));
    assert!(s.len() <= 56, "status {}", s.len());
    let h = frame(&Message::Heartbeat { seq: u32::MAX });
    assert!(h.len() <= 11, "heartbeat {}", h.len());
}
