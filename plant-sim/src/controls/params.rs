//! A model's constants declared once: each DYR field's name, unit, the
//! values it may take and what a zero means. The reader takes the field
//! order from it, validation its messages, and docs/psse.md its tables
//! ([`table`]; a test keeps the page equal to it).

use super::{ControlError, need};

/// What values a constant may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Any finite number.
    Any,
    /// Greater than zero.
    Positive,
    /// Zero or more.
    NonNegative,
    /// Zero or more; zero bypasses the block named (a time constant whose
    /// lag, lead-lag or filter is then taken out, as PSS/E reads it).
    Bypass(&'static str),
}

/// One DYR constant of a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Param {
    /// The field's name as PSS/E's model documentation writes it.
    pub name: &'static str,
    /// "s", "pu", "deg" or "" (a code or a ratio).
    pub unit: &'static str,
    pub rule: Rule,
    /// What it is, in a few words.
    pub meaning: &'static str,
}

/// A constant: `p(name, unit, rule, meaning)`.
pub const fn p(name: &'static str, unit: &'static str, rule: Rule, meaning: &'static str) -> Param {
    Param { name, unit, rule, meaning }
}

/// Check `values` (in the declaration's order) against `params`: each is
/// finite and within its rule. Checks between constants (a maximum above
/// its minimum, a lead needing its lag) stay with the model.
pub fn check(params: &[Param], values: &[f64]) -> Result<(), ControlError> {
    debug_assert_eq!(params.len(), values.len());
    for (q, &x) in params.iter().zip(values) {
        need(x.is_finite(), q.name, || format!("{x} is not a number"))?;
        let unit = if q.unit.is_empty() { String::new() } else { format!(" {}", q.unit) };
        match q.rule {
            Rule::Any => {}
            Rule::Positive => need(x > 0.0, q.name, || format!("{x}{unit} must be positive"))?,
            Rule::NonNegative => need(x >= 0.0, q.name, || format!("{x}{unit} must not be negative"))?,
            Rule::Bypass(block) => {
                need(x >= 0.0, q.name, || format!("{x}{unit} must not be negative (0 bypasses {block})"))?
            }
        }
    }
    Ok(())
}

/// The rule in a docs table's words.
fn rule_text(r: Rule) -> String {
    match r {
        Rule::Any => "any".into(),
        Rule::Positive => "> 0".into(),
        Rule::NonNegative => ">= 0".into(),
        Rule::Bypass(block) => format!(">= 0; 0 bypasses {block}"),
    }
}

/// The model's constants as a Markdown table, in DYR order (docs/psse.md
/// holds one per model that declares them; a test compares).
pub fn table(params: &[Param]) -> String {
    let mut s = String::from("| # | field | unit | values | meaning |\n|---|---|---|---|---|\n");
    for (i, q) in params.iter().enumerate() {
        let unit = if q.unit.is_empty() { "-" } else { q.unit };
        s.push_str(&format!("| {} | {} | {} | {} | {} |\n", i + 1, q.name, unit, rule_text(q.rule), q.meaning));
    }
    s
}

/// The field names, in DYR order (a model's `FIELDS`).
pub const fn names<const N: usize>(params: &[Param; N]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = params[i].name;
        i += 1;
    }
    out
}

/// `a` then `b` (a record's codes then its constants, or shared constants
/// then a model's own; N = A + B, checked when the constant is evaluated).
pub const fn join<T: Copy, const A: usize, const B: usize, const N: usize>(a: &[T; A], b: &[T; B]) -> [T; N] {
    assert!(A + B == N && N > 0);
    let mut out = [if A > 0 { a[0] } else { b[0] }; N];
    let mut i = 0;
    while i < N {
        out[i] = if i < A { a[i] } else { b[i - A] };
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: [Param; 3] = [
        p("T", "s", Rule::Bypass("the lag"), "a lag"),
        p("K", "pu", Rule::Positive, "a gain"),
        p("X", "", Rule::Any, "anything"),
    ];

    #[test]
    fn rules_name_the_field_and_the_bypass() {
        assert!(check(&P, &[0.0, 1.0, -3.0]).is_ok());
        let e = check(&P, &[-1.0, 1.0, 0.0]).unwrap_err();
        assert_eq!((e.field, e.reason.as_str()), ("T", "-1 s must not be negative (0 bypasses the lag)"));
        assert_eq!(check(&P, &[0.0, 0.0, 0.0]).unwrap_err().field, "K");
        assert_eq!(check(&P, &[0.0, 1.0, f64::NAN]).unwrap_err().reason, "NaN is not a number");
    }

    #[test]
    fn the_table_lists_every_field_in_order() {
        let t = table(&P);
        assert!(t.contains("| 1 | T | s | >= 0; 0 bypasses the lag | a lag |"), "{t}");
        assert!(t.contains("| 3 | X | - | any | anything |"), "{t}");
        assert_eq!(names(&P), ["T", "K", "X"]);
    }
}
