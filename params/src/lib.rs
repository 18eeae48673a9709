//! Checked parameters, each declared once.
//!
//! `#[params]` on a struct reads every field's `#[param(default = .., range = LO..=HI)]` and
//! writes the serde default, the JSON Schema's `minimum`/`maximum` and an implementation of
//! [`Ranged`], so the default, the doc comment and the range of a parameter sit on the field
//! itself and cannot drift apart. Checks that relate two fields (a range's lower end below its
//! upper end) stay in the owner's `check`; [`Ranged`] reports the per-field ranges, all at
//! once, NaN failing every one.

pub use eventpro_params_macros::params;

// The paths the macro writes (`::eventpro_params::...`) resolve in this crate's own tests too.
extern crate self as eventpro_params;

/// A value outside its declared range: the field's dotted path and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct RangeProblem {
    pub field: String,
    pub message: String,
}

/// A struct whose fields carry declared ranges (implemented by `#[params]`).
pub trait Ranged {
    /// Pushes one problem per value outside its range; field paths start with `prefix`.
    fn range_problems(&self, prefix: &str, out: &mut Vec<RangeProblem>);

    /// Every range problem, paths from the struct's own fields.
    fn out_of_range(&self) -> Vec<RangeProblem> {
        let mut out = Vec::new();
        self.range_problems("", &mut out);
        out
    }
}

impl<T: Ranged> Ranged for Option<T> {
    fn range_problems(&self, prefix: &str, out: &mut Vec<RangeProblem>) {
        if let Some(v) = self {
            v.range_problems(prefix, out);
        }
    }
}

impl<T: Ranged> Ranged for Vec<T> {
    fn range_problems(&self, prefix: &str, out: &mut Vec<RangeProblem>) {
        for (i, v) in self.iter().enumerate() {
            v.range_problems(&field_path(prefix, &i.to_string()), out);
        }
    }
}

/// `prefix.name`, or `name` at the top.
pub fn field_path(prefix: &str, name: &str) -> String {
    if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") }
}

/// A value a declared range applies to: a number, or an optional value, array or list of them
/// (each item checked, its index in the path).
pub trait InRange {
    fn check_in(&self, field: &str, lo: f64, hi: f64, out: &mut Vec<RangeProblem>);
}

macro_rules! numbers {
    ($($t:ty),*) => {$(
        impl InRange for $t {
            fn check_in(&self, field: &str, lo: f64, hi: f64, out: &mut Vec<RangeProblem>) {
                let v = *self as f64;
                if !(v >= lo && v <= hi) {
                    out.push(RangeProblem {
                        field: field.to_string(),
                        message: format!("{self} is out of range: expected {lo} to {hi}"),
                    });
                }
            }
        }
    )*};
}
numbers!(f64, f32, i8, i16, i32, i64, u8, u16, u32, u64, usize);

impl<T: InRange> InRange for Option<T> {
    fn check_in(&self, field: &str, lo: f64, hi: f64, out: &mut Vec<RangeProblem>) {
        if let Some(v) = self {
            v.check_in(field, lo, hi, out);
        }
    }
}

impl<T: InRange> InRange for [T] {
    fn check_in(&self, field: &str, lo: f64, hi: f64, out: &mut Vec<RangeProblem>) {
        for (i, v) in self.iter().enumerate() {
            v.check_in(&field_path(field, &i.to_string()), lo, hi, out);
        }
    }
}

impl<T: InRange, const N: usize> InRange for [T; N] {
    fn check_in(&self, field: &str, lo: f64, hi: f64, out: &mut Vec<RangeProblem>) {
        self.as_slice().check_in(field, lo, hi, out);
    }
}

impl<T: InRange> InRange for Vec<T> {
    fn check_in(&self, field: &str, lo: f64, hi: f64, out: &mut Vec<RangeProblem>) {
        self.as_slice().check_in(field, lo, hi, out);
    }
}

#[cfg(test)]
mod tests;
