//! A claim of the thesis checked on our runs, as data: the report, the tables and
//! `summary.json` read its fields, never its text.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One claim: what is claimed, the thesis's number (where it gives one), ours, whether
/// it holds, and the numbers the verdict was computed from.
///
/// ```
/// use empowered_experiments::reproduce::claim::Claim;
/// let c = Claim::new("reaching.entropy-rises", "outcome entropy rises with β")
///     .ours("−9.1 → −6.2 → −1.1")
///     .thesis("−11.0 → −8.7 → −5.7")
///     .number("first", -9.1)
///     .holds(true);
/// assert_eq!(c.holds, Some(true));
/// assert_eq!(c.line(), "outcome entropy rises with β: holds (ours: −9.1 → −6.2 → −1.1; the thesis: −11.0 → −8.7 → −5.7)");
/// let json = serde_json::to_string(&c).unwrap();
/// assert_eq!(serde_json::from_str::<Claim>(&json).unwrap(), c);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// A stable identifier, `<reproduction>.<slug>`, e.g. `reaching.entropy-rises`.
    pub id: String,
    /// What is claimed, in words.
    pub statement: String,
    /// The thesis's value, where it gives one.
    pub thesis: Option<String>,
    /// Our value, as shown in the tables and the report.
    pub ours: String,
    /// Whether the claim holds on our runs; `None`: not checked (a measurement without a
    /// criterion, or a check the run's settings do not allow).
    pub holds: Option<bool>,
    /// The numbers behind the verdict, by name (non-finite values are written as `null`).
    #[serde(with = "crate::nan_as_null::map")]
    pub numbers: BTreeMap<String, f64>,
}

impl Claim {
    /// A claim not (yet) checked, with no numbers.
    pub fn new(id: impl Into<String>, statement: impl Into<String>) -> Claim {
        Claim {
            id: id.into(),
            statement: statement.into(),
            thesis: None,
            ours: String::new(),
            holds: None,
            numbers: BTreeMap::new(),
        }
    }

    /// With our value.
    pub fn ours(mut self, ours: impl Into<String>) -> Claim {
        self.ours = ours.into();
        self
    }

    /// With the thesis's value.
    pub fn thesis(mut self, thesis: impl Into<String>) -> Claim {
        self.thesis = Some(thesis.into());
        self
    }

    /// With the verdict.
    pub fn holds(mut self, holds: bool) -> Claim {
        self.holds = Some(holds);
        self
    }

    /// With one more number behind the verdict.
    pub fn number(mut self, name: impl Into<String>, value: f64) -> Claim {
        self.numbers.insert(name.into(), value);
        self
    }

    /// A claim that cannot be checked with the run's settings, and why.
    pub fn unchecked(id: impl Into<String>, statement: impl Into<String>, why: &str) -> Claim {
        Claim::new(id, statement).ours(format!("not checked: {why}"))
    }

    /// The verdict as a word: `holds`, `fails` or `not checked`.
    pub fn verdict_word(&self) -> &'static str {
        match self.holds {
            Some(true) => "holds",
            Some(false) => "FAILS",
            None => "not checked",
        }
    }

    /// One line for the Markdown tables: the statement, the verdict, ours and the thesis's.
    pub fn line(&self) -> String {
        let mut s = format!("{}: {}", self.statement, self.verdict_word());
        let ours = (!self.ours.is_empty()).then(|| format!("ours: {}", self.ours));
        let thesis = self.thesis.as_ref().map(|t| format!("the thesis: {t}"));
        let parts: Vec<String> = ours.into_iter().chain(thesis).collect();
        if !parts.is_empty() {
            s.push_str(&format!(" ({})", parts.join("; ")));
        }
        s
    }
}

/// How many claims hold, fail, and were not checked.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Tally {
    /// Claims that hold.
    pub holds: usize,
    /// Claims that fail.
    pub fails: usize,
    /// Claims without a verdict.
    pub unchecked: usize,
}

impl Tally {
    /// Counts `claims`.
    pub fn of<'a>(claims: impl IntoIterator<Item = &'a Claim>) -> Tally {
        let mut t = Tally::default();
        for c in claims {
            match c.holds {
                Some(true) => t.holds += 1,
                Some(false) => t.fails += 1,
                None => t.unchecked += 1,
            }
        }
        t
    }
}

/// The claims as a Markdown list.
pub fn markdown_list(claims: &[Claim]) -> String {
    claims.iter().map(|c| format!("- {}\n", c.line())).collect()
}
