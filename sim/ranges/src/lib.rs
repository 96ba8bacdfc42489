//! Config checks that state their allowed range.
//!
//! A config's validation checks each field through [`Ranges::check`], which notes the field's allowed range in the
//! words of the error it returns. Run on the defaults (where every check is made), the same validation gives every
//! field's range ([`Ranges::into_vec`]), which the config reference prints: the ranges shown are the ranges enforced.

use std::fmt::Display;

/// A field outside its allowed range: the config error every validation returns through [`Ranges::check`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("config field `{field}` = {value}: allowed {allowed}")]
pub struct OutOfRange {
    /// The field's dotted path (`time.dt_swarm`; a list's entry as `params[2]`).
    pub field: String,
    pub value: String,
    pub allowed: String,
}

/// The allowed ranges a validation states as it checks, one per (field, range), in check order.
#[derive(Debug, Default, Clone)]
pub struct Ranges(Vec<(String, String)>);

impl Ranges {
    /// Note `field`'s `allowed` range (a list's `[i]` dropped: one range for the list), then fail unless `ok`
    /// (a float field must also be finite: pass `ok` with `is_finite()` in it where it matters).
    pub fn check(
        &mut self,
        field: &str,
        value: impl Display,
        ok: bool,
        allowed: &str,
    ) -> Result<(), OutOfRange> {
        let name = field.split('[').next().unwrap_or(field);
        if !self.0.iter().any(|(f, a)| f == name && a == allowed) {
            self.0.push((name.to_string(), allowed.to_string()));
        }
        if ok {
            Ok(())
        } else {
            Err(OutOfRange {
                field: field.to_string(),
                value: value.to_string(),
                allowed: allowed.to_string(),
            })
        }
    }

    /// The (field, range) pairs noted so far.
    pub fn into_vec(self) -> Vec<(String, String)> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_check_notes_its_range_once_and_fails_naming_it() {
        let mut r = Ranges::default();
        assert!(r.check("a[0]", 1, true, ">= 1").is_ok());
        assert!(r.check("a[1]", 2, true, ">= 1").is_ok());
        let e = r.check("b", -1.5, false, "> 0").unwrap_err();
        assert_eq!(e.to_string(), "config field `b` = -1.5: allowed > 0");
        assert_eq!(
            r.into_vec(),
            [("a".into(), ">= 1".into()), ("b".into(), "> 0".into())]
        );
    }
}
