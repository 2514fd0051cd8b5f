//! ROS 2 message definitions (`.msg`): the field list rosidl reads from them, enough for the
//! type description a type hash is computed over (ROS 2 design, "Interface definition":
//! <https://docs.ros.org/en/rolling/Concepts/Basic/About-Interfaces.html>).
//!
//! One field per line, `TYPE NAME [DEFAULT]`; `#` starts a comment; `TYPE NAME=VALUE` is a
//! constant, which is not a field (constants are not part of the type description). `TYPE` is a
//! primitive (`bool byte char float32 float64 int8 … uint64 string wstring`), a bounded string
//! (`string<=N`), or another message — `pkg/Name`, or `Name` in the same package — each
//! optionally an array: `[N]` (fixed), `[<=N]` (bounded sequence), `[]` (unbounded sequence).
//! Defaults are read past and dropped: rosidl leaves them out of the hash.

use crate::error::{ProtocolError, Result};

/// A field's element type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BaseType {
    /// A primitive, by its `FieldType.msg` id (`type_description_interfaces`: int8 2 … byte 16).
    Primitive(u8),
    /// `string`, or `string<=N` (`Some(N)`).
    String(Option<u32>),
    /// `wstring`, or `wstring<=N`.
    WString(Option<u32>),
    /// Another message, by full name (`std_msgs/msg/Header`).
    Nested(String),
}

/// Whether and how a field repeats its element.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// One element.
    Single,
    /// `[N]`.
    Array(u32),
    /// `[<=N]`.
    Bounded(u32),
    /// `[]`.
    Unbounded,
}

/// A field's type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldType {
    /// The element.
    pub base: BaseType,
    /// The repetition.
    pub container: Container,
}

/// One field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
}

/// A message definition: its full name and fields in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MsgDef {
    /// `pkg/msg/Name`.
    pub name: String,
    /// The fields, in definition order.
    pub fields: Vec<Field>,
}

/// The `FieldType.msg` id of a primitive `.msg` type name (`char` is a `uint8` in ROS 2, `byte`
/// an octet).
fn primitive_id(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        _ => return None,
    })
}

fn err(interface: &str, line: usize, reason: impl Into<String>) -> ProtocolError {
    ProtocolError::Interface {
        interface: interface.to_owned(),
        line,
        reason: reason.into(),
    }
}

fn number(s: &str) -> Option<u32> {
    s.parse().ok().filter(|n| *n > 0)
}

/// `Foo[3]` → (`Foo`, Array(3)); `Foo[<=3]`, `Foo[]`; `Foo` → Single.
fn split_container(token: &str) -> std::result::Result<(&str, Container), String> {
    let Some((base, rest)) = token.split_once('[') else {
        return Ok((token, Container::Single));
    };
    let inner = rest
        .strip_suffix(']')
        .ok_or_else(|| format!("{token:?}: an array type ends with ']'"))?;
    let container = if inner.is_empty() {
        Container::Unbounded
    } else if let Some(n) = inner.strip_prefix("<=") {
        Container::Bounded(number(n).ok_or_else(|| format!("{token:?}: bad bound"))?)
    } else {
        Container::Array(number(inner).ok_or_else(|| format!("{token:?}: bad size"))?)
    };
    Ok((base, container))
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The element type of `base` in package `package`.
fn base_type(package: &str, base: &str) -> std::result::Result<BaseType, String> {
    if let Some(id) = primitive_id(base) {
        return Ok(BaseType::Primitive(id));
    }
    let bounded = |prefix: &str| -> Option<std::result::Result<Option<u32>, String>> {
        let rest = base.strip_prefix(prefix)?;
        if rest.is_empty() {
            return Some(Ok(None));
        }
        Some(
            rest.strip_prefix("<=")
                .and_then(number)
                .map(Some)
                .ok_or_else(|| format!("{base:?}: a bounded string is {prefix}<=N")),
        )
    };
    if let Some(b) = bounded("wstring") {
        return b.map(BaseType::WString);
    }
    if let Some(b) = bounded("string") {
        return b.map(BaseType::String);
    }
    let (pkg, name) = base.split_once('/').unwrap_or((package, base));
    if !is_identifier(pkg) || !is_identifier(name) {
        return Err(format!("{base:?}: not a primitive type nor a message name"));
    }
    Ok(BaseType::Nested(format!("{pkg}/msg/{name}")))
}

/// Parses the definition of `full_name` (`pkg/msg/Name`).
pub fn parse(full_name: &str, text: &str) -> Result<MsgDef> {
    let package = match full_name.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", name] if is_identifier(pkg) && is_identifier(name) => pkg,
        _ => return Err(err(full_name, 0, "an interface's name is pkg/msg/Name")),
    };
    let mut fields: Vec<Field> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut tokens = line.split_whitespace();
        let (Some(ty), Some(name)) = (tokens.next(), tokens.next()) else {
            return Err(err(
                full_name,
                i + 1,
                format!("{line:?}: expected TYPE NAME"),
            ));
        };
        if name.contains('=') || tokens.clone().next().is_some_and(|t| t.starts_with('=')) {
            continue; // a constant
        }
        let (base, container) = split_container(ty).map_err(|e| err(full_name, i + 1, e))?;
        let base = base_type(package, base).map_err(|e| err(full_name, i + 1, e))?;
        if !is_identifier(name) {
            return Err(err(full_name, i + 1, format!("{name:?}: not a field name")));
        }
        if fields.iter().any(|f| f.name == name) {
            return Err(err(
                full_name,
                i + 1,
                format!("{name:?}: a second field of that name"),
            ));
        }
        fields.push(Field {
            name: name.to_owned(),
            ty: FieldType { base, container },
        });
    }
    if fields.is_empty() {
        return Err(err(full_name, 0, "no fields"));
    }
    Ok(MsgDef {
        name: full_name.to_owned(),
        fields,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn fields_arrays_nested_types_and_what_is_not_a_field() {
        let text = "# a comment\nstd_msgs/Header header  # trailing\nstring[] name\n\
                    float64[3] xyz\nuint8[<=4] small\nPoint p\nint32 FOO=3\nfloat64 w 1.0\n\
                    string<=8 short\n";
        let d = parse("pkg/msg/T", text).unwrap();
        let names: Vec<_> = d.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "name", "xyz", "small", "p", "w", "short"]);
        assert_eq!(
            d.fields[0].ty.base,
            BaseType::Nested("std_msgs/msg/Header".into())
        );
        assert_eq!(d.fields[2].ty.container, Container::Array(3));
        assert_eq!(d.fields[3].ty.container, Container::Bounded(4));
        assert_eq!(
            d.fields[4].ty.base,
            BaseType::Nested("pkg/msg/Point".into())
        );
        assert_eq!(d.fields[6].ty.base, BaseType::String(Some(8)));
    }

    #[test]
    fn bad_definitions_name_the_line() {
        for (text, want) in [
            ("float64", "line 1"),
            ("int32 x\nfloat65! y", "line 2"),
            ("int32[x] v", "bad size"),
            ("int32 x\nint32 x", "second field"),
            ("# only a comment", "no fields"),
        ] {
            let e = parse("pkg/msg/T", text).unwrap_err().to_string();
            assert!(
                e.contains(want) && e.starts_with("pkg/msg/T"),
                "{text:?}: {e}"
            );
        }
        assert!(parse("pkg/T", "int32 x").is_err());
    }
}
