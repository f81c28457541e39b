//! Validation of scenario parameters, each named by its dotted path in the scenario file
//! (`robot.torso_mass_kg`), against the physical range declared beside the field's own
//! `check` function. Every crate that owns parameters (model, world, plant, control,
//! navigation, vision, simulation) checks its own fields with a [`Checker`]; the scenario
//! collects the errors and reports each by name, before anything runs or is allocated.
//!
//! Ranges are physical: a mass, a length or a gain has an upper bound as well as a lower one,
//! so that a typo of a few orders of magnitude is refused where it is written, not found later
//! as an overflow, a huge allocation or a robot that cannot move.

/// A parameter that failed validation: names the field (its full path in the scenario file),
/// the value found and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` = {value}: {reason}")]
pub struct FieldError {
    /// Dotted path of the field in the scenario file, e.g. `robot.torso_mass_kg`.
    pub field: String,
    /// The offending value, as written.
    pub value: String,
    /// What was expected.
    pub reason: String,
}

/// Collects validation errors under a dotted path prefix.
#[derive(Debug, Default)]
pub struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    /// A new, empty checker.
    pub fn new() -> Self {
        Self::default()
    }
    /// Records an error for `field` (full dotted path).
    pub fn fail(&mut self, field: &str, value: impl std::fmt::Display, reason: &str) {
        self.errors.push(FieldError {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        });
    }
    /// `value` must be a finite number.
    pub fn finite(&mut self, field: &str, value: f64) -> bool {
        if value.is_finite() {
            true
        } else {
            self.fail(field, value, "must be a finite number");
            false
        }
    }
    /// `value` must be finite, strictly positive and at most `max`, the largest value the
    /// quantity can physically take for this robot and its slope (declared at the call, in the
    /// field's units). Values below [`SMALLEST`] are refused too: no length, mass, gain,
    /// stiffness or time of the robot is nearer zero, and below it the arithmetic underflows.
    pub fn positive(&mut self, field: &str, value: f64, max: f64) {
        if self.finite(field, value) {
            if value <= 0.0 {
                self.fail(
                    field,
                    num(value),
                    &format!("must be greater than 0 (at most {})", num(max)),
                );
            } else if !(SMALLEST..=max).contains(&value) {
                self.fail(
                    field,
                    num(value),
                    &format!(
                        "must be between {} and {} (its physical range)",
                        num(SMALLEST),
                        num(max)
                    ),
                );
            }
        }
    }
    /// `value` must be finite, not negative, and 0 or between [`SMALLEST`] and `max` (see
    /// [`Checker::positive`]).
    pub fn non_negative(&mut self, field: &str, value: f64, max: f64) {
        if self.finite(field, value) {
            if value < 0.0 {
                self.fail(
                    field,
                    num(value),
                    &format!("must not be negative (0 to {})", num(max)),
                );
            } else if value != 0.0 && !(SMALLEST..=max).contains(&value) {
                self.fail(
                    field,
                    num(value),
                    &format!(
                        "must be 0 or between {} and {} (its physical range)",
                        num(SMALLEST),
                        num(max)
                    ),
                );
            }
        }
    }
    /// `value` must be finite and within `[lo, hi]`.
    pub fn within(&mut self, field: &str, value: f64, lo: f64, hi: f64) {
        if self.finite(field, value) && !(lo..=hi).contains(&value) {
            self.fail(
                field,
                num(value),
                &format!("must be between {} and {}", num(lo), num(hi)),
            );
        }
    }
    /// A count (of frames, sightings, pixels, steps) must be within `[lo, hi]`.
    pub fn count(&mut self, field: &str, value: u64, lo: u64, hi: u64) {
        if !(lo..=hi).contains(&value) {
            self.fail(field, value, &format!("must be between {lo} and {hi}"));
        }
    }
    /// The errors found so far.
    pub fn errors(&self) -> &[FieldError] {
        &self.errors
    }
    /// Consumes the checker: `Ok` when nothing failed.
    pub fn finish(self) -> Result<(), Vec<FieldError>> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(self.errors)
        }
    }
}

/// Reads at most `max_bytes` of the file at `path`: a file larger than that (or a device that
/// never ends, such as `/dev/zero`) is refused with an error that says the bound, before it
/// fills the memory. Every file a user names (scenario, elevation grid, key, image, image set,
/// log) is read through this, with the bound its reader documents.
pub fn read_bounded(path: &std::path::Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {max_bytes} bytes, the most this file may hold"),
        ));
    }
    Ok(bytes)
}

/// [`read_bounded`] for a text file: UTF-8 or an error that says it is not.
pub fn read_text_bounded(path: &std::path::Path, max_bytes: u64) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, max_bytes)?).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not a text file (not valid UTF-8)",
        )
    })
}

/// A number as a user reads it: plain for everyday magnitudes, in e-notation beyond them.
fn num(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The smallest magnitude a positive parameter may take, SI units.
pub const SMALLEST: f64 = 1e-9;

/// `x` kept within `[lo, hi]` without the panics of `f64::clamp` when the bounds come from
/// parameters or measurements: bounds that cross give `hi`, a NaN bound is ignored, and a NaN
/// `x` gives `lo` (or `hi` if `lo` is NaN).
#[inline]
pub fn bound(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

#[cfg(test)]
mod tests {
    use super::{bound, Checker};

    #[test]
    fn reads_are_bounded() {
        let dir = std::env::temp_dir().join(format!("skibot-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let f = dir.join("ten.txt");
        std::fs::write(&f, "0123456789").expect("write");
        assert_eq!(
            super::read_text_bounded(&f, 10).expect("fits"),
            "0123456789"
        );
        let e = super::read_bounded(&f, 9).expect_err("too large");
        assert!(e.to_string().contains("larger than 9 bytes"), "{e}");
        std::fs::write(&f, [0xff, 0xfe]).expect("write");
        assert!(super::read_text_bounded(&f, 10).is_err());
        #[cfg(unix)]
        assert!(super::read_bounded(std::path::Path::new("/dev/zero"), 1 << 20).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn ranges_refuse_by_name_on_both_sides() {
        let mut c = Checker::new();
        c.positive("a.mass_kg", 5.0, 100.0);
        c.non_negative("a.damping", 0.0, 10.0);
        c.within("a.angle_deg", -3.0, -10.0, 10.0);
        assert!(c.errors().is_empty());
        c.positive("a.mass_kg", 0.0, 100.0);
        c.positive("b.mass_kg", 1e3, 100.0);
        c.positive("c.mass_kg", 1e-300, 100.0);
        c.non_negative("d.damping", -1.0, 10.0);
        c.non_negative("e.damping", 11.0, 10.0);
        c.within("f.angle_deg", f64::NAN, -10.0, 10.0);
        c.within("g.angle_deg", -1e8, -10.0, 10.0);
        let names: Vec<&str> = c.errors().iter().map(|e| e.field.as_str()).collect();
        assert_eq!(
            names,
            [
                "a.mass_kg",
                "b.mass_kg",
                "c.mass_kg",
                "d.damping",
                "e.damping",
                "f.angle_deg",
                "g.angle_deg"
            ]
        );
        assert!(
            c.errors()[1].to_string().contains("between 1e-9 and 100"),
            "{}",
            c.errors()[1]
        );
        assert!(
            c.errors()[6].to_string().contains("-1e8"),
            "{}",
            c.errors()[6]
        );
    }

    #[test]
    fn bound_never_panics_and_agrees_with_clamp_when_clamp_would_not_panic() {
        assert_eq!(bound(3.0, 0.5, 0.4), 0.4);
        assert_eq!(bound(f64::NAN, -1.0, 1.0), -1.0);
        assert_eq!(bound(0.3, f64::NAN, 1.0), 0.3);
        for (x, lo, hi) in [(2.0, -1.0, 1.0), (-2.0, -1.0, 1.0), (0.2, -1.0, 1.0)] {
            assert_eq!(bound(x, lo, hi), x.clamp(lo, hi));
        }
    }
}
