//! The system file: JSON `{"a": n×n, "b": n×m, "c": p×n, "d": p×m}` with row-major nested
//! arrays, plus `"ts"` (seconds) for discrete time — the layout users export from MATLAB
//! (`jsonencode(struct('a',A,...))`) or python-control (`sys.A.tolist()`).
//!
//! `d` is always required, so the input and output counts are known when n = 0; with n = 0,
//! `a` and `b` may be `[]` and `c` may be `[]` or p empty rows. Every error names the field and
//! the shape that was expected. A document whose system sits under a `"system"` or `"plant"`
//! key (as in the reference fixtures) is read from there.

use nalgebra::DMatrix;
use serde_json::{Map, Value};

use crate::error::{Result, SynthError};
use crate::{DSs, Ss};

/// A system read from a file: continuous, or discrete when `"ts"` is present.
#[derive(Clone, Debug)]
pub enum SystemFile {
    /// No `"ts"` field.
    Continuous(Ss),
    /// With `"ts"`.
    Discrete(DSs),
}

fn parse_err(msg: String) -> SynthError {
    SynthError::Parse(msg)
}

/// Read a row-major nested array into a matrix with `cols` columns when it has no rows.
fn matrix_field(
    obj: &Map<String, Value>,
    field: &str,
    cols_if_empty: usize,
) -> Result<DMatrix<f64>> {
    let v = obj.get(field).ok_or_else(|| {
        parse_err(format!(
            "missing field \"{field}\" (a row-major array of rows)"
        ))
    })?;
    let rows = v.as_array().ok_or_else(|| {
        parse_err(format!(
            "field \"{field}\" must be an array of rows, got {}",
            kind(v)
        ))
    })?;
    let mut data: Vec<Vec<f64>> = Vec::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        let row = row.as_array().ok_or_else(|| {
            parse_err(format!(
                "\"{field}\"[{i}] must be an array of numbers, got {}",
                kind(row)
            ))
        })?;
        let mut out = Vec::with_capacity(row.len());
        for (j, x) in row.iter().enumerate() {
            let x = x.as_f64().ok_or_else(|| {
                parse_err(format!(
                    "\"{field}\"[{i}][{j}] must be a number, got {}",
                    kind(x)
                ))
            })?;
            out.push(x);
        }
        data.push(out);
    }
    let ncols = data.first().map_or(cols_if_empty, Vec::len);
    if let Some((i, r)) = data.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(parse_err(format!(
            "\"{field}\" is ragged: row 0 has {ncols} entries, row {i} has {}",
            r.len()
        )));
    }
    Ok(DMatrix::from_fn(data.len(), ncols, |i, j| data[i][j]))
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// Check a shape, naming the field and what was expected and why.
fn expect_shape(field: &str, m: &DMatrix<f64>, rows: usize, cols: usize, why: &str) -> Result<()> {
    if m.shape() != (rows, cols) {
        return Err(parse_err(format!(
            "\"{field}\" must be {rows}×{cols} ({why}), got {}×{}",
            m.nrows(),
            m.ncols()
        )));
    }
    Ok(())
}

/// Parse a system from a JSON value.
pub fn system_from_json(v: &Value) -> Result<SystemFile> {
    let obj = v.as_object().ok_or_else(|| {
        parse_err(format!(
            "a system file must be a JSON object with a, b, c, d; got {}",
            kind(v)
        ))
    })?;
    if !obj.contains_key("a") {
        let inner = ["system", "plant"]
            .iter()
            .find_map(|k| obj.get(*k).filter(|x| x.is_object()));
        if let Some(inner) = inner {
            return system_from_json(inner);
        }
    }
    let d = matrix_field(obj, "d", 0)?;
    let (p, m) = d.shape();
    let a = matrix_field(obj, "a", 0)?;
    let n = a.nrows();
    expect_shape("a", &a, n, n, "square")?;
    let mut b = matrix_field(obj, "b", m)?;
    if n == 0 && b.nrows() == 0 {
        b = DMatrix::zeros(0, m);
    }
    expect_shape("b", &b, n, m, "n×m: rows of a by columns of d")?;
    let mut c = matrix_field(obj, "c", n)?;
    if n == 0 && c.nrows() == 0 {
        c = DMatrix::zeros(p, 0);
    }
    expect_shape("c", &c, p, n, "p×n: rows of d by columns of a")?;
    match obj.get("ts") {
        None | Some(Value::Null) => Ok(SystemFile::Continuous(Ss::new(a, b, c, d)?)),
        Some(t) => {
            let ts = t.as_f64().ok_or_else(|| {
                parse_err(format!(
                    "\"ts\" must be a number of seconds, got {}",
                    kind(t)
                ))
            })?;
            Ok(SystemFile::Discrete(
                DSs::new_discrete(a, b, c, d, ts).map_err(|e| parse_err(format!("\"ts\": {e}")))?,
            ))
        }
    }
}

/// Parse a system from JSON text.
pub fn system_from_str(text: &str) -> Result<SystemFile> {
    let v: Value =
        serde_json::from_str(text).map_err(|e| parse_err(format!("not valid JSON: {e}")))?;
    system_from_json(&v)
}

/// Read a system file.
pub fn read_system(path: &std::path::Path) -> Result<SystemFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| parse_err(format!("cannot read {}: {e}", path.display())))?;
    system_from_str(&text).map_err(|e| parse_err(format!("{}: {e}", path.display())))
}

/// Read a file that must hold a continuous-time system.
pub fn read_continuous(path: &std::path::Path) -> Result<Ss> {
    match read_system(path)? {
        SystemFile::Continuous(s) => Ok(s),
        SystemFile::Discrete(_) => Err(parse_err(format!(
            "{}: expected a continuous-time system (no \"ts\" field)",
            path.display()
        ))),
    }
}

fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|i| Value::Array((0..m.ncols()).map(|j| Value::from(m[(i, j)])).collect()))
            .collect(),
    )
}

/// A continuous system as a JSON object.
pub fn continuous_to_json(sys: &Ss) -> Value {
    serde_json::json!({"a": rows(sys.a()), "b": rows(sys.b()), "c": rows(sys.c()), "d": rows(sys.d())})
}

/// A discrete system as a JSON object, with `"ts"`.
pub fn discrete_to_json(sys: &DSs) -> Value {
    serde_json::json!({"a": rows(sys.a()), "b": rows(sys.b()), "c": rows(sys.c()), "d": rows(sys.d()), "ts": sys.ts_s()})
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        match system_from_str(text) {
            Ok(_) => panic!("expected an error for {text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn round_trip_continuous_and_discrete() {
        let text = r#"{"a": [[-1, 0], [0, -2]], "b": [[1], [1]], "c": [[1, 1]], "d": [[0]]}"#;
        let SystemFile::Continuous(s) = system_from_str(text).unwrap() else {
            panic!("continuous")
        };
        assert_eq!((s.nstates(), s.ninputs(), s.noutputs()), (2, 1, 1));
        let back = system_from_json(&continuous_to_json(&s)).unwrap();
        assert!(matches!(back, SystemFile::Continuous(ref t) if *t == s));
        let dt = r#"{"a": [[0.5]], "b": [[1]], "c": [[1]], "d": [[0]], "ts": 0.01}"#;
        let SystemFile::Discrete(d) = system_from_str(dt).unwrap() else {
            panic!("discrete")
        };
        assert_eq!(d.ts_s(), 0.01);
    }

    #[test]
    fn static_gain_with_empty_state_blocks() {
        let text = r#"{"a": [], "b": [], "c": [[], []], "d": [[1, 2, 3], [4, 5, 6]]}"#;
        let SystemFile::Continuous(s) = system_from_str(text).unwrap() else {
            panic!("continuous")
        };
        assert_eq!((s.nstates(), s.ninputs(), s.noutputs()), (0, 3, 2));
        let text = r#"{"a": [], "b": [], "c": [], "d": [[1]]}"#;
        assert!(system_from_str(text).is_ok());
        let nested = r#"{"name": "x", "system": {"a": [], "b": [], "c": [], "d": [[1]]}}"#;
        assert!(system_from_str(nested).is_ok());
    }

    #[test]
    fn errors_name_the_field_and_shape() {
        assert!(err(r#"{"a": [[1]], "b": [[1]], "c": [[1]]}"#).contains("missing field \"d\""));
        assert!(
            err(r#"{"a": [[1, 2]], "b": [[1]], "c": [[1]], "d": [[0]]}"#)
                .contains("\"a\" must be 1×1")
        );
        assert!(
            err(r#"{"a": [[1]], "b": [[1, 2]], "c": [[1]], "d": [[0]]}"#)
                .contains("\"b\" must be 1×1")
        );
        assert!(
            err(r#"{"a": [[1]], "b": [[1]], "c": [[1], [2]], "d": [[0]]}"#)
                .contains("\"c\" must be 1×1")
        );
        assert!(
            err(r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0, 1], [2]]}"#).contains("ragged")
        );
        assert!(err(r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [["x"]]}"#)
            .contains("\"d\"[0][0] must be a number"));
        assert!(
            err(r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0]], "ts": -1}"#).contains("ts")
        );
        assert!(err(r#"[1, 2]"#).contains("JSON object"));
        assert!(err(r#"{"a": "#).contains("not valid JSON"));
    }
}
