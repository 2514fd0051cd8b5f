//! RIHS01 type hashes (REP-2011), as `rosidl_generator_type_description` computes them
//! (`rosidl_generator_type_description/__init__.py` of ros2/rosidl, commit 0941985:
//! `serialize_field_type`, `extract_full_type_description`, `calculate_type_hash`):
//!
//! 1. the type's description: its name and fields, each field's type as `type_id` (the
//!    `FieldType.msg` id: the element's id, plus 48 for an array, 96 for a bounded sequence,
//!    144 for an unbounded one), `capacity` (an array's size, else 0 — a bounded sequence's
//!    bound is *not* in it), `string_capacity` (a bounded string's bound, else 0) and
//!    `nested_type_name`; default values left out;
//! 2. with every type it references, transitively, sorted by name;
//! 3. as JSON in Python's `json.dumps` spelling with separators `", "` and `": "`, ASCII only,
//!    keys in that order;
//! 4. SHA-256 of that text, `RIHS01_` and 64 hex digits.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use super::msg_def::{self, BaseType, Container, Field, MsgDef};
use crate::error::{ProtocolError, Result};

/// Known interfaces by full name; hashes computed over them.
#[derive(Clone, Debug, Default)]
pub struct Registry {
    defs: BTreeMap<String, MsgDef>,
}

fn type_id(f: &Field) -> u32 {
    let element = match &f.ty.base {
        BaseType::Primitive(id) => u32::from(*id),
        BaseType::Nested(_) => 1,
        BaseType::String(None) => 17,
        BaseType::WString(None) => 18,
        BaseType::String(Some(_)) => 21,
        BaseType::WString(Some(_)) => 22,
    };
    element
        + match f.ty.container {
            Container::Single => 0,
            Container::Array(_) => 48,
            Container::Bounded(_) => 96,
            Container::Unbounded => 144,
        }
}

/// `json.dumps` of a string with `ensure_ascii`: quotes, backslashes, control and non-ASCII
/// characters escaped.
fn json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_ascii() && !c.is_ascii_control() => out.push(c),
            c => {
                let mut units = [0u16; 2];
                for u in c.encode_utf16(&mut units) {
                    // Into a String: cannot fail.
                    let _ = write!(out, "\\u{u:04x}"); // into a String: cannot fail
                }
            }
        }
    }
    out.push('"');
}

fn individual(out: &mut String, d: &MsgDef) {
    out.push_str("{\"type_name\": ");
    json_str(out, &d.name);
    out.push_str(", \"fields\": [");
    for (i, f) in d.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_str(out, &f.name);
        let capacity = match f.ty.container {
            Container::Array(n) => n,
            _ => 0,
        };
        let string_capacity = match &f.ty.base {
            BaseType::String(Some(n)) | BaseType::WString(Some(n)) => *n,
            _ => 0,
        };
        let nested = match &f.ty.base {
            BaseType::Nested(n) => n.as_str(),
            _ => "",
        };
        // into a String: cannot fail
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": \
             {string_capacity}, \"nested_type_name\": ",
            type_id(f)
        );
        json_str(out, nested);
        out.push_str("}}");
    }
    out.push_str("]}");
}

impl Registry {
    /// The interfaces of [`super::STANDARD`].
    pub fn standard() -> Result<Self> {
        let mut r = Self::default();
        for (name, text) in super::STANDARD {
            r.add(msg_def::parse(name, text)?);
        }
        Ok(r)
    }

    /// Adds (or replaces) a definition.
    pub fn add(&mut self, def: MsgDef) {
        self.defs.insert(def.name.clone(), def);
    }

    /// The definition of `name`, if known.
    pub fn get(&self, name: &str) -> Option<&MsgDef> {
        self.defs.get(name)
    }

    fn def(&self, name: &str, from: &str) -> Result<&MsgDef> {
        self.defs.get(name).ok_or_else(|| ProtocolError::Interface {
            interface: from.to_owned(),
            line: 0,
            reason: format!("references {name}, which is not defined"),
        })
    }

    /// Every type `name` references, transitively, sorted by name.
    fn references(&self, name: &str) -> Result<BTreeSet<String>> {
        let mut seen = BTreeSet::new();
        let mut queue = vec![name.to_owned()];
        while let Some(n) = queue.pop() {
            for f in &self.def(&n, name)?.fields {
                if let BaseType::Nested(t) = &f.ty.base {
                    if seen.insert(t.clone()) {
                        queue.push(t.clone());
                    }
                }
            }
        }
        Ok(seen)
    }

    /// The text the hash of `name` is taken over (steps 1–3 of the module documentation).
    pub fn description_json(&self, name: &str) -> Result<String> {
        let mut out = String::from("{\"type_description\": ");
        individual(&mut out, self.def(name, name)?);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, r) in self.references(name)?.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            individual(&mut out, self.def(r, name)?);
        }
        out.push_str("]}");
        Ok(out)
    }

    /// The RIHS01 hash of `name`: `RIHS01_` and 64 hex digits.
    pub fn type_hash(&self, name: &str) -> Result<String> {
        let digest = Sha256::digest(self.description_json(name)?.as_bytes());
        let mut out = String::from("RIHS01_");
        for b in digest {
            // Into a String: cannot fail.
            let _ = write!(out, "{b:02x}"); // into a String: cannot fail
        }
        Ok(out)
    }
}
