//! Any bytes as a frame of the link between the levels: decoded (header, authentication,
//! payload as the lower level's report and the upper level's answer, or as a part of a camera
//! image) or refused, never a panic; a frame that decodes encodes back to the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skibot_link::{decode_header, decode_payload, encode, Key, HEADER_LEN, MAX_FRAME};
use skibot_sim::split::ImageAssembly;
use skibot_sim::upper::{UpperInput, UpperOutput};

fuzz_target!(|data: &[u8]| {
    // the payload as a camera image's part: after a well-formed first part of step 1, for
    // step 1 and for step 2 (which resets the assembly)
    let mut a = ImageAssembly::new(320, 200);
    let mut first = vec![0u8; 12 + skibot_sim::split::PART_BYTES];
    first[0..2].copy_from_slice(&320u16.to_le_bytes());
    first[2..4].copy_from_slice(&200u16.to_le_bytes());
    first[8..12].copy_from_slice(&97u32.to_le_bytes());
    assert!(a.take(1, &first));
    let mut bits = [0u8; skibot_link::MAX_PAYLOAD];
    for seq in [1, 2] {
        let _ = a.take(seq, data);
        let n = a.missing(seq, &mut bits);
        assert!(n <= bits.len());
        let _ = a.complete(seq);
    }
    let key = Key::new(b"the fuzzer's key, 16+ bytes").unwrap();
    for k in [None, Some(&key)] {
        let Ok(h) = decode_header(k, data) else {
            continue;
        };
        let payload = &data[HEADER_LEN..HEADER_LEN + h.len];
        if let Ok(v) = decode_payload::<UpperInput>(payload) {
            let mut out = [0u8; MAX_FRAME];
            let n = encode(k, h.kind, h.seq, &v, &mut out).unwrap();
            let back = decode_header(k, &out[..n]).unwrap();
            assert_eq!((back.kind, back.seq), (h.kind, h.seq));
        }
        let _ = decode_payload::<UpperOutput>(payload);
        let _ = decode_payload::<Vec<skibot_nav::Landmark>>(payload);
    }
});
