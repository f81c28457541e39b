//! Any bytes as a camera image (PNG or JPEG by content): decoded or refused, and what decodes
//! goes through the fence detector; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skibot_vision::{Camera, CameraParams, Detector, DetectorParams, Pose};

fuzz_target!(|data: &[u8]| {
    let Ok(img) = skibot_vision::io::decode(data) else {
        return;
    };
    if img.width * img.height > 1 << 20 {
        return;
    }
    let cam = Camera::new(
        &CameraParams {
            width: img.width,
            height: img.height,
            ..Default::default()
        },
        Pose {
            position: [0.0, 0.0, 0.9],
            heading: 0.0,
            pitch: 0.14,
            roll: 0.2,
        },
    );
    let mut det = Detector::new(&DetectorParams::default());
    let mut out = Vec::new();
    det.detect(&img, &cam, &mut out);
});
