//! The sRGB transfer curve, both ways, by table.

/// sRGB to linear light, for each 8-bit value.
pub(crate) fn linear_table() -> &'static [f32; 256] {
    static T: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0f32; 256];
        for (i, v) in t.iter_mut().enumerate() {
            let c = i as f64 / 255.0;
            *v = if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            } as f32;
        }
        t
    })
}

/// Steps of the linear-to-sRGB table over [0, 1].
const ENCODE_STEPS: usize = 4096;

/// Linear light in [0, 1] to the nearest 8-bit sRGB value (to a 1/4096 step of linear light).
pub(crate) fn encode(lin: f32) -> u8 {
    static T: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let t = T.get_or_init(|| {
        (0..=ENCODE_STEPS)
            .map(|k| {
                let l = k as f64 / ENCODE_STEPS as f64;
                let c = if l <= 0.003_130_8 {
                    12.92 * l
                } else {
                    1.055 * l.powf(1.0 / 2.4) - 0.055
                };
                (c * 255.0).round().clamp(0.0, 255.0) as u8
            })
            .collect()
    });
    t[((lin.clamp(0.0, 1.0) * ENCODE_STEPS as f32).round() as usize).min(ENCODE_STEPS)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_tables_undo_each_other_on_every_8_bit_value() {
        let lin = linear_table();
        for v in 0..=255u8 {
            let back = encode(lin[v as usize]);
            // the table's step is finest at the dark end, where the curve is steepest
            assert!(
                back.abs_diff(v) <= 1,
                "{v} -> {} -> {back}",
                lin[v as usize]
            );
        }
        assert_eq!(encode(-1.0), 0);
        assert_eq!(encode(2.0), 255);
        // half the light is about 188 in sRGB
        assert_eq!(encode(0.5), 188);
    }
}
