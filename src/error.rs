//! The crate's one error type. The Python bindings map it to exceptions in one place
//! (`src/python/errors.rs`), so every message here is written for a user to read.

use thiserror::Error;

/// Everything that can go wrong when configuring or driving a simulation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DdmrError {
    /// A configuration field has a value that is not allowed.
    #[error("invalid configuration: `{field}` = {value}: {reason}")]
    InvalidConfig {
        field: String,
        value: String,
        reason: String,
    },
    /// An action handed to `step` is unusable (wrong length, NaN, infinite).
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// A scenario (JSON or preset name) could not be understood.
    #[error("invalid scenario: {0}")]
    InvalidScenario(String),
    /// `step` was called before `reset`.
    #[error("the simulation must be reset before it is stepped")]
    NotReset,
    /// A caller-provided buffer, index or seed list does not fit the simulation.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument { name: String, reason: String },
    /// A saved state (pickle) could not be restored.
    #[error("invalid saved state: {0}")]
    InvalidState(String),
    /// Memory for the requested number of environments could not be allocated.
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    /// A long call was stopped by its caller's check ([`crate::interrupt::Check`]).
    #[error("interrupted")]
    Interrupted,
    /// A batch step was interrupted part-way: some envs stepped, others did not.
    #[error(
        "the last step of this batch was interrupted part-way (some envs stepped, the others \
         not): reset it before stepping it again"
    )]
    StepInterrupted,
}

impl From<crate::interrupt::Interrupted> for DdmrError {
    fn from(_: crate::interrupt::Interrupted) -> Self {
        DdmrError::Interrupted
    }
}

impl DdmrError {
    /// Shorthand for [`DdmrError::InvalidConfig`].
    pub fn config(field: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        DdmrError::InvalidConfig {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl DdmrError {
    /// Shorthand for [`DdmrError::InvalidArgument`].
    pub fn argument(name: &str, reason: impl Into<String>) -> Self {
        DdmrError::InvalidArgument {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}

/// Edit distance between `a` and `b`: the fewest single-character insertions,
/// deletions, substitutions or swaps of two neighbours that turn one into the other
/// (optimal string alignment), counted in characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    // d[i][j]: distance between a[..i] and b[..j], three rows kept.
    let mut prev2 = vec![0usize; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0usize; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + sub);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                cur[j] = cur[j].min(prev2[j - 2] + 1);
            }
        }
        std::mem::swap(&mut prev2, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate `word` was most likely meant to be, if any is close: the same up to
/// case, within an edit distance of a third of the word's length (at least 1), or one
/// containing the other (at least 3 characters). Ties go to the first candidate. None
/// if `word` is a candidate itself (no misspelling).
pub fn did_you_mean<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    if candidates.contains(&word) {
        return None;
    }
    let w = word.to_lowercase();
    let limit = w.chars().count().max(3) / 3;
    candidates
        .iter()
        .filter_map(|c| {
            let lc = c.to_lowercase();
            let d = edit_distance(&w, &lc);
            let (short, long) = if w.len() <= lc.len() {
                (&w, &lc)
            } else {
                (&lc, &w)
            };
            let contains = short.chars().count() >= 3 && long.contains(short.as_str());
            (d <= limit || contains).then_some((d, *c))
        })
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// `"a", "b", "c"`: the allowed values as a message lists them.
pub fn quoted_list(allowed: &[&str]) -> String {
    allowed
        .iter()
        .map(|a| format!("{a:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `; did you mean "x"?` when `word` is close to one of `allowed`, else nothing.
pub fn suggestion(word: &str, allowed: &[&str]) -> String {
    did_you_mean(word, allowed)
        .map(|c| format!("; did you mean {c:?}?"))
        .unwrap_or_default()
}

impl DdmrError {
    /// [`DdmrError::InvalidConfig`] for a `value` of `field` that is not one of `allowed`:
    /// the allowed values and, for a near miss, the one probably meant.
    pub fn choice(field: &str, value: &str, allowed: &[&str]) -> Self {
        DdmrError::config(
            field,
            format!("{value:?}"),
            format!(
                "not one of {}{}",
                quoted_list(allowed),
                suggestion(value, allowed)
            ),
        )
    }
}

/// What a serde error in a user's JSON says, in the user's terms: the `field` (its
/// path, dotted, `[i]` for list items; `root` for the document itself), the `value`
/// found there and the `reason`, with the allowed values and a "did you mean" for an
/// unknown enum value or key, and without serde's line and column (a kwarg has none).
#[derive(Debug, Clone, PartialEq)]
pub struct SerdeProblem {
    pub field: String,
    pub value: String,
    pub reason: String,
}

/// The longest a quoted value gets in a message.
const QUOTE_MAX: usize = 120;

fn quote_value(v: Option<&serde_json::Value>) -> String {
    let s = match v {
        Some(v) => serde_json::to_string(v).unwrap_or_default(),
        None => "?".into(),
    };
    if s.chars().count() > QUOTE_MAX {
        format!("{}…", s.chars().take(QUOTE_MAX).collect::<String>())
    } else {
        s
    }
}

/// The backtick-quoted names of a serde "expected" clause (`` one of `a`, `b` ``,
/// `` `a` or `b` ``).
fn backticked(s: &str) -> Vec<&str> {
    s.split('`').skip(1).step_by(2).collect()
}

/// serde's message without its " at line L column C" (kept when `keep_position`: for a
/// document that is not JSON at all, where the position is the only pointer into it).
pub fn serde_message(e: &serde_json::Error, keep_position: bool) -> String {
    let s = e.to_string();
    if e.line() == 0 || keep_position {
        return s;
    }
    let tail = format!(" at line {} column {}", e.line(), e.column());
    s.strip_suffix(&tail).map(str::to_string).unwrap_or(s)
}

/// The names of a unit-variant serde enum `T` (the "expected" list of the error for an
/// empty name), in declaration order.
pub fn variant_names<T: serde::de::DeserializeOwned>() -> Vec<String> {
    match serde_json::from_str::<T>("\"\"") {
        Ok(_) => Vec::new(),
        Err(e) => {
            let msg = e.to_string();
            match msg.split_once("`, expected ") {
                Some((_, expected)) => backticked(expected).into_iter().map(String::from).collect(),
                None => Vec::new(),
            }
        }
    }
}

impl SerdeProblem {
    /// Explains `e`, an error deserialising `doc` (the parsed document, if it parses),
    /// whose fields are named under `root` (`None`: top-level fields by their own name,
    /// the document itself `config`).
    pub fn new(
        root: Option<&str>,
        doc: Option<&serde_json::Value>,
        e: serde_path_to_error::Error<serde_json::Error>,
    ) -> SerdeProblem {
        use serde_path_to_error::Segment;
        let segments: Vec<Segment> = e.path().iter().cloned().collect();
        // A document that parsed as JSON has no syntax error: the position is noise.
        let msg = serde_message(e.inner(), doc.is_none());
        // The field a segment list names, and the value the document holds there.
        let name = |segs: &[Segment]| -> String {
            let mut out = root.unwrap_or("").to_string();
            for s in segs {
                match s {
                    Segment::Seq { index } => out.push_str(&format!("[{index}]")),
                    Segment::Map { key } | Segment::Enum { variant: key } => {
                        if !out.is_empty() {
                            out.push('.');
                        }
                        out.push_str(key);
                    }
                    Segment::Unknown => out.push_str(".?"),
                }
            }
            if out.is_empty() {
                "config".into()
            } else {
                out
            }
        };
        let at = |segs: &[Segment]| -> Option<&serde_json::Value> {
            let mut v = doc?;
            for s in segs {
                v = match s {
                    Segment::Seq { index } => v.get(index)?,
                    Segment::Map { key } | Segment::Enum { variant: key } => v.get(key)?,
                    Segment::Unknown => return None,
                };
            }
            Some(v)
        };
        if let Some(rest) = msg.strip_prefix("unknown field `") {
            // The path ends at the unknown key: name its object, quote what it holds.
            if let Some((key, expected)) = rest.split_once("`, expected ") {
                let parent = &segments[..segments.len().saturating_sub(1)];
                let allowed = backticked(expected);
                let allowed_text = if allowed.is_empty() {
                    "it takes no keys".to_string()
                } else {
                    format!("allowed keys: {}", quoted_list(&allowed))
                };
                return SerdeProblem {
                    field: name(parent),
                    value: quote_value(at(parent)),
                    reason: format!(
                        "unknown key {key:?}; {allowed_text}{}",
                        suggestion(key, &allowed)
                    ),
                };
            }
        }
        if let Some(rest) = msg.strip_prefix("unknown variant `") {
            if let Some((value, expected)) = rest.split_once("`, expected ") {
                let allowed = backticked(expected);
                return SerdeProblem {
                    field: name(&segments),
                    value: format!("{value:?}"),
                    reason: format!(
                        "not one of {}{}",
                        quoted_list(&allowed),
                        suggestion(value, &allowed)
                    ),
                };
            }
        }
        SerdeProblem {
            field: name(&segments),
            value: quote_value(at(&segments)),
            reason: msg,
        }
    }

    /// As a [`DdmrError::InvalidConfig`].
    pub fn into_config(self) -> DdmrError {
        DdmrError::InvalidConfig {
            field: self.field,
            value: self.value,
            reason: self.reason,
        }
    }
}

/// Deserialises a `T` from the JSON `json`; an error is a [`SerdeProblem`] with fields
/// named under `root` (see [`SerdeProblem::new`]).
pub fn from_json_explained<T: serde::de::DeserializeOwned>(
    root: Option<&str>,
    json: &str,
) -> std::result::Result<T, SerdeProblem> {
    let de = &mut serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let doc = serde_json::from_str::<serde_json::Value>(json).ok();
        SerdeProblem::new(root, doc.as_ref(), e)
    })
}

/// [`from_json_explained`] for a document already parsed.
pub fn from_value_explained<T: serde::de::DeserializeOwned>(
    root: Option<&str>,
    doc: serde_json::Value,
) -> std::result::Result<T, SerdeProblem> {
    let copy = doc.clone();
    serde_path_to_error::deserialize(doc).map_err(|e| SerdeProblem::new(root, Some(&copy), e))
}

/// Fails with [`DdmrError::InvalidArgument`] unless `buf` (named `name`) holds exactly
/// `want` values.
pub fn require_len<T>(name: &str, buf: &[T], want: usize) -> Result<()> {
    if buf.len() == want {
        Ok(())
    } else {
        Err(DdmrError::argument(
            name,
            format!("needs {want} values, got {}", buf.len()),
        ))
    }
}

/// Fails with [`DdmrError::InvalidArgument`] unless `i < n` (env index `name`).
pub fn require_index(name: &str, i: usize, n: usize) -> Result<()> {
    if i < n {
        Ok(())
    } else {
        Err(DdmrError::argument(
            name,
            format!("env index {i} out of range for {n} envs"),
        ))
    }
}

/// The largest magnitude any number of a scenario or a configuration may have. Far
/// beyond anything physical, it keeps every product the loop forms (gains × speeds ×
/// errors, squares) finite, so a validated input can never turn an observation into
/// NaN through inf − inf.
pub const MAGNITUDE_LIMIT: f64 = 1e6;

/// Fails with [`DdmrError::InvalidConfig`] naming the first number in `v` (a serialised
/// scenario or config; `what` names it) whose magnitude exceeds [`MAGNITUDE_LIMIT`].
pub fn require_magnitudes(what: &str, v: &serde_json::Value) -> Result<()> {
    fn walk(v: &serde_json::Value, path: &mut String) -> Option<(String, f64)> {
        match v {
            serde_json::Value::Number(n) => {
                let x = n.as_f64().unwrap_or(f64::INFINITY);
                (x.abs() > MAGNITUDE_LIMIT).then(|| (path.clone(), x))
            }
            serde_json::Value::Array(a) => a.iter().enumerate().find_map(|(i, c)| {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                let r = walk(c, path);
                path.truncate(len);
                r
            }),
            serde_json::Value::Object(m) => m.iter().find_map(|(k, c)| {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                let r = walk(c, path);
                path.truncate(len);
                r
            }),
            _ => None,
        }
    }
    match walk(v, &mut String::new()) {
        None => Ok(()),
        Some((path, x)) => Err(DdmrError::config(
            &format!("{what}.{path}"),
            x,
            format!("magnitude must be at most {MAGNITUDE_LIMIT:e}"),
        )),
    }
}

pub type Result<T> = std::result::Result<T, DdmrError>;

/// The smallest value a field that must be positive may take. Such fields are scales
/// and denominators (masses, lengths, speeds, periods, gains): below this their
/// reciprocals overflow the products the loop forms.
pub const POSITIVE_MIN: f64 = 1e-9;

/// Fails with a [`DdmrError::InvalidConfig`] unless `value` is finite and at least
/// [`POSITIVE_MIN`].
pub(crate) fn require_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= POSITIVE_MIN {
        Ok(())
    } else {
        Err(DdmrError::config(
            field,
            value,
            format!("must be a finite number > 0 (at least {POSITIVE_MIN:e})"),
        ))
    }
}

/// Fails unless `value` is finite and >= 0.
pub(crate) fn require_non_negative(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(DdmrError::config(
            field,
            value,
            "must be a finite number >= 0",
        ))
    }
}

/// Fails unless `value` is finite.
pub(crate) fn require_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DdmrError::config(field, value, "must be finite"))
    }
}

/// Fails unless `lo <= value <= hi`.
pub(crate) fn require_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(DdmrError::config(
            field,
            value,
            format!("must lie in [{lo}, {hi}]"),
        ))
    }
}

/// `period / dt` as an integer, or an error naming `field` if `dt` (named `dt_name`)
/// does not divide it.
pub(crate) fn steps_per(field: &str, period: f64, dt_name: &str, dt: f64) -> Result<usize> {
    let ratio = period / dt;
    let n = ratio.round();
    if n < 1.0 || (ratio - n).abs() > 1e-6 * n.max(1.0) {
        return Err(DdmrError::config(
            field,
            period,
            format!("must be a positive whole multiple of {dt_name} = {dt} s"),
        ));
    }
    Ok(n as usize)
}
