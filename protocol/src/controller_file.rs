//! The controller file: a designed H∞ controller as plain matrix data, written by
//! `teleop-synth` and loaded by the master site.
//!
//! TOML, with matrices as arrays of rows. The controller follows the convention of DESIGN.md,
//! `u = K y` with `y` the signals named in `inputs` (in order) and `u` those in `outputs`;
//! `[continuous]` is the designed (and possibly reduced) controller, `[discrete]` its
//! discretization at `ts_s`. The same controller acts on each of the `axes` axes.
//!
//! ```toml
//! format_version = 1
//! content_hash = "3f5a…"          # see below
//! ts_s = 0.001
//! gamma = 1.8
//! beta = 0.32
//! design_delay_s = 0.0
//! pade_order = 0
//! n_p = 10.0
//! n_f = 40.0
//! axes = 1
//! inputs = ["x_m", "x_s"]
//! outputs = ["f_ma", "f_sa"]
//!
//! [provenance]
//! source = "preset:kappa1"        # or "config:<path>"
//! tool_version = "teleop-synth 0.1.0"
//! created_unix_s = 1700000000
//!
//! [continuous]
//! a = [[-1.0, 0.0], [0.0, -2.0]]  # n×n
//! b = [[1.0, 0.0], [0.0, 1.0]]    # n×m, m = inputs.len()
//! c = [[1.0, 1.0], [0.0, 1.0]]    # p×n, p = outputs.len()
//! d = [[0.0, 0.0], [0.0, 0.0]]    # p×m
//!
//! [discrete]                      # same m and p; n may differ
//! a = …
//! ```
//!
//! **Content hash.** `content_hash` is the lowercase hex SHA-256 of a canonical byte string
//! built from every other field, in this order: `format_version`, `provenance.source`,
//! `provenance.tool_version`, `provenance.created_unix_s`, `ts_s`, `gamma`, `beta`,
//! `design_delay_s`, `pade_order`, `n_p`, `n_f`, `axes`, `inputs`, `outputs`, `continuous.a`,
//! `.b`, `.c`, `.d`, `discrete.a`, `.b`, `.c`, `.d`. The string starts with
//! `teleop-controller-file\0`; each field adds its dotted name, a `0x00` byte and its value:
//! an integer as a little-endian `u64`; a float as the little-endian `u64` of its IEEE-754 bits
//! (so the hash depends on the exact value, not on how TOML spells it); a string as its byte
//! length (`u64` LE) and its UTF-8 bytes; a list of strings as its length and each string; a
//! matrix as its number of rows, then each row as its length and its floats. Loading recomputes
//! the hash and rejects a file whose content does not match it.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{ProtocolError, Result};

/// The format version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// Most axes a controller file may declare (the messages carry at most this many).
pub const MAX_AXES: u32 = crate::messages::MAX_AXES as u32;

/// Where a controller came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// `preset:<name>` or `config:<path>`.
    pub source: String,
    /// Name and version of the tool that designed it, e.g. `teleop-synth 0.1.0`.
    pub tool_version: String,
    /// Creation time, seconds since the Unix epoch.
    pub created_unix_s: u64,
}

/// State-space matrices `(A, B, C, D)`, each as a list of rows.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpaceMatrices {
    /// n×n.
    pub a: Vec<Vec<f64>>,
    /// n×m.
    pub b: Vec<Vec<f64>>,
    /// p×n.
    pub c: Vec<Vec<f64>>,
    /// p×m.
    pub d: Vec<Vec<f64>>,
}

impl StateSpaceMatrices {
    /// Number of states (rows of `a`).
    pub fn nstates(&self) -> usize {
        self.a.len()
    }
}

/// A controller file. Fields are public for building one; call [`ControllerFile::seal`] to set
/// the hash before saving.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Hex SHA-256 of the canonical content (see the module documentation).
    pub content_hash: String,
    /// Control period the discrete controller is for, s.
    pub ts_s: f64,
    /// Achieved H∞ norm γ.
    pub gamma: f64,
    /// Achieved β (the paper's κ).
    pub beta: f64,
    /// One-way delay the design assumed, s (0 for none).
    pub design_delay_s: f64,
    /// Order of the Padé approximant of that delay (0 when there is no delay).
    pub pade_order: u32,
    /// Motion scaling `n_p` (x_m = n_p x_s).
    pub n_p: f64,
    /// Force scaling `n_f` (f_ma = n_f f_e).
    pub n_f: f64,
    /// Number of axes the controller is applied to, 1 to 6.
    pub axes: u32,
    /// Controller input signals, in order (e.g. `["x_m", "x_s"]`).
    pub inputs: Vec<String>,
    /// Controller output signals, in order (e.g. `["f_ma", "f_sa"]`).
    pub outputs: Vec<String>,
    /// Origin of the design.
    pub provenance: Provenance,
    /// The continuous-time controller.
    pub continuous: StateSpaceMatrices,
    /// Its discretization at `ts_s`.
    pub discrete: StateSpaceMatrices,
}

fn field_err(field: impl Into<String>, message: impl Into<String>) -> ProtocolError {
    ProtocolError::ControllerFile {
        field: field.into(),
        message: message.into(),
    }
}

/// Rows and columns of a list of rows; an error if the rows differ in length.
fn shape(field: &str, m: &[Vec<f64>]) -> Result<(usize, usize)> {
    let cols = m.first().map_or(0, Vec::len);
    if let Some((i, row)) = m.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(field_err(
            field,
            format!("row {i} has {} entries, row 0 has {cols}", row.len()),
        ));
    }
    Ok((m.len(), cols))
}

/// Checks `m` is `rows`×`cols` and finite. With zero rows the column count is not written in
/// TOML (an empty list), so any empty matrix is accepted there.
fn check_matrix(field: &str, m: &[Vec<f64>], rows: usize, cols: usize) -> Result<()> {
    let (r, c) = shape(field, m)?;
    if r != rows || (r > 0 && c != cols) {
        return Err(field_err(
            field,
            format!("expected {rows}×{cols}, got {r}×{c}"),
        ));
    }
    for (i, row) in m.iter().enumerate() {
        if let Some(j) = row.iter().position(|x| !x.is_finite()) {
            return Err(field_err(format!("{field}[{i}][{j}]"), "not finite"));
        }
    }
    Ok(())
}

fn check_system(prefix: &str, s: &StateSpaceMatrices, m: usize, p: usize) -> Result<()> {
    let n = s.nstates();
    check_matrix(&format!("{prefix}.a"), &s.a, n, n)?;
    check_matrix(&format!("{prefix}.b"), &s.b, n, m)?;
    check_matrix(&format!("{prefix}.c"), &s.c, p, n)?;
    check_matrix(&format!("{prefix}.d"), &s.d, p, m)
}

fn check_signals(field: &str, names: &[String]) -> Result<()> {
    if names.is_empty() {
        return Err(field_err(field, "no signals"));
    }
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() || name.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(field_err(
                format!("{field}[{i}]"),
                format!("{name:?} is not a signal name (empty, or has whitespace)"),
            ));
        }
        if names[..i].contains(name) {
            return Err(field_err(
                format!("{field}[{i}]"),
                format!("{name:?} repeated"),
            ));
        }
    }
    Ok(())
}

fn check_positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(field_err(field, format!("{v} must be finite and > 0")))
    }
}

/// A TOML basic string (quotes and escapes as TOML requires).
fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_owned()).to_string()
}

fn toml_strs(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|s| toml_str(s)).collect();
    format!("[{}]", items.join(", "))
}

/// `name = [` then one row per line; `{:?}` of an `f64` is its shortest round-trip spelling,
/// which is valid TOML for finite values (`1.0`, `-0.0`, `1e-300`). (Every `let _ = write…!` of
/// this file writes into a `String`, whose `fmt::Write` cannot fail.)
fn emit_matrix(t: &mut String, name: &str, m: &[Vec<f64>]) {
    if m.is_empty() {
        let _ = writeln!(t, "{name} = []");
        return;
    }
    let _ = writeln!(t, "{name} = [");
    for row in m {
        let items: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
        let _ = writeln!(t, "    [{}],", items.join(", "));
    }
    let _ = writeln!(t, "]");
}

/// Appends the canonical encoding of one field (see the module documentation).
struct Canonical(Sha256);

impl Canonical {
    fn tag(&mut self, name: &str) {
        self.0.update(name.as_bytes());
        self.0.update([0u8]);
    }
    fn len(&mut self, n: usize) {
        self.0.update((n as u64).to_le_bytes());
    }
    fn int(&mut self, name: &str, v: u64) {
        self.tag(name);
        self.0.update(v.to_le_bytes());
    }
    fn float(&mut self, name: &str, v: f64) {
        self.tag(name);
        self.0.update(v.to_bits().to_le_bytes());
    }
    fn raw_str(&mut self, s: &str) {
        self.len(s.len());
        self.0.update(s.as_bytes());
    }
    fn str(&mut self, name: &str, s: &str) {
        self.tag(name);
        self.raw_str(s);
    }
    fn strs(&mut self, name: &str, v: &[String]) {
        self.tag(name);
        self.len(v.len());
        v.iter().for_each(|s| self.raw_str(s));
    }
    fn matrix(&mut self, name: &str, m: &[Vec<f64>]) {
        self.tag(name);
        self.len(m.len());
        for row in m {
            self.len(row.len());
            row.iter()
                .for_each(|x| self.0.update(x.to_bits().to_le_bytes()));
        }
    }
    fn system(&mut self, prefix: &str, s: &StateSpaceMatrices) {
        self.matrix(&format!("{prefix}.a"), &s.a);
        self.matrix(&format!("{prefix}.b"), &s.b);
        self.matrix(&format!("{prefix}.c"), &s.c);
        self.matrix(&format!("{prefix}.d"), &s.d);
    }
}

impl ControllerFile {
    /// Checks every field: format version, provenance, `ts_s > 0`, γ, β, scalings, delay and
    /// Padé order, axes, signal names, matrix shapes and finiteness. The error names the field.
    pub fn validate(&self) -> Result<()> {
        if self.format_version != FORMAT_VERSION {
            return Err(field_err(
                "format_version",
                format!(
                    "{} is not supported (this reader knows {FORMAT_VERSION})",
                    self.format_version
                ),
            ));
        }
        let src = &self.provenance.source;
        let known = ["preset:", "config:"]
            .iter()
            .any(|p| src.len() > p.len() && src.starts_with(p));
        if !known {
            return Err(field_err(
                "provenance.source",
                format!("{src:?} is not preset:<name> or config:<path>"),
            ));
        }
        if self.provenance.tool_version.is_empty() {
            return Err(field_err("provenance.tool_version", "empty"));
        }
        check_positive("ts_s", self.ts_s)?;
        check_positive("gamma", self.gamma)?;
        check_positive("beta", self.beta)?;
        check_positive("n_p", self.n_p)?;
        check_positive("n_f", self.n_f)?;
        self.check_delay()?;
        if !(1..=MAX_AXES).contains(&self.axes) {
            return Err(field_err(
                "axes",
                format!("{} is not 1 to {MAX_AXES}", self.axes),
            ));
        }
        check_signals("inputs", &self.inputs)?;
        check_signals("outputs", &self.outputs)?;
        let (m, p) = (self.inputs.len(), self.outputs.len());
        check_system("continuous", &self.continuous, m, p)?;
        check_system("discrete", &self.discrete, m, p)
    }

    fn check_delay(&self) -> Result<()> {
        let t = self.design_delay_s;
        if !(t.is_finite() && t >= 0.0) {
            return Err(field_err(
                "design_delay_s",
                format!("{t} must be finite and >= 0"),
            ));
        }
        if (t == 0.0) != (self.pade_order == 0) {
            return Err(field_err(
                "pade_order",
                format!(
                    "{} with design_delay_s = {t}: a delay needs an order >= 1, no delay needs 0",
                    self.pade_order
                ),
            ));
        }
        Ok(())
    }

    /// Hex SHA-256 of the canonical content, `content_hash` excluded.
    pub fn compute_hash(&self) -> String {
        let mut h = Canonical(Sha256::new());
        h.0.update(b"teleop-controller-file\0");
        h.int("format_version", u64::from(self.format_version));
        h.str("provenance.source", &self.provenance.source);
        h.str("provenance.tool_version", &self.provenance.tool_version);
        h.int("provenance.created_unix_s", self.provenance.created_unix_s);
        h.float("ts_s", self.ts_s);
        h.float("gamma", self.gamma);
        h.float("beta", self.beta);
        h.float("design_delay_s", self.design_delay_s);
        h.int("pade_order", u64::from(self.pade_order));
        h.float("n_p", self.n_p);
        h.float("n_f", self.n_f);
        h.int("axes", u64::from(self.axes));
        h.strs("inputs", &self.inputs);
        h.strs("outputs", &self.outputs);
        h.system("continuous", &self.continuous);
        h.system("discrete", &self.discrete);
        h.0.finalize()
            .iter()
            .fold(String::with_capacity(64), |mut s, b| {
                // Into a String: cannot fail.
                let _ = write!(s, "{b:02x}"); // into a String: cannot fail
                s
            })
    }

    /// Validates the content and sets `content_hash`.
    pub fn seal(&mut self) -> Result<()> {
        self.validate()?;
        self.content_hash = self.compute_hash();
        Ok(())
    }

    /// Checks that `content_hash` matches the content.
    pub fn verify_hash(&self) -> Result<()> {
        let computed = self.compute_hash();
        if computed == self.content_hash {
            Ok(())
        } else {
            Err(ProtocolError::HashMismatch {
                stored: self.content_hash.clone(),
                computed,
            })
        }
    }

    /// Parses, validates and checks the hash.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let file: ControllerFile =
            toml::from_str(text).map_err(|e| ProtocolError::Toml(e.to_string()))?;
        file.validate()?;
        file.verify_hash()?;
        Ok(file)
    }

    /// The TOML text of a valid, sealed file: the layout of the module documentation, one
    /// matrix row per line, floats in Rust's shortest round-trip form (exact on reload).
    pub fn to_toml_string(&self) -> Result<String> {
        self.validate()?;
        self.verify_hash()?;
        Ok(self.emit())
    }

    fn emit(&self) -> String {
        // Writes into a String: cannot fail (see `emit_matrix`).
        let mut t = String::with_capacity(4096);
        let _ = writeln!(
            t,
            "# teleop controller file; content_hash covers every other field."
        );
        let _ = writeln!(t, "format_version = {}", self.format_version);
        let _ = writeln!(t, "content_hash = {}", toml_str(&self.content_hash));
        for (k, v) in [
            ("ts_s", self.ts_s),
            ("gamma", self.gamma),
            ("beta", self.beta),
            ("design_delay_s", self.design_delay_s),
        ] {
            // Into a String: cannot fail.
            let _ = writeln!(t, "{k} = {v:?}");
        }
        let _ = writeln!(t, "pade_order = {}", self.pade_order);
        let _ = writeln!(t, "n_p = {:?}\nn_f = {:?}", self.n_p, self.n_f);
        let _ = writeln!(t, "axes = {}", self.axes);
        let _ = writeln!(t, "inputs = {}", toml_strs(&self.inputs));
        let _ = writeln!(t, "outputs = {}", toml_strs(&self.outputs));
        let p = &self.provenance;
        let _ = writeln!(t, "\n[provenance]\nsource = {}", toml_str(&p.source));
        let _ = writeln!(t, "tool_version = {}", toml_str(&p.tool_version));
        let _ = writeln!(t, "created_unix_s = {}", p.created_unix_s);
        for (name, sys) in [
            ("continuous", &self.continuous),
            ("discrete", &self.discrete),
        ] {
            let (n, m, q) = (sys.nstates(), self.inputs.len(), self.outputs.len());
            // Into a String: cannot fail.
            let _ = writeln!(t, "\n[{name}]\n# {n} states, {m} inputs, {q} outputs");
            for (k, mat) in [("a", &sys.a), ("b", &sys.b), ("c", &sys.c), ("d", &sys.d)] {
                emit_matrix(&mut t, k, mat);
            }
        }
        t
    }

    /// Reads `path` with [`ControllerFile::from_toml_str`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ProtocolError::Io {
            context: format!("reading controller file {}", path.display()),
            error: source,
        })?;
        Self::from_toml_str(&text)
    }

    /// Writes a valid, sealed file to `path`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let text = self.to_toml_string()?;
        std::fs::write(path, text).map_err(|source| ProtocolError::Io {
            context: format!("writing controller file {}", path.display()),
            error: source,
        })
    }
}
