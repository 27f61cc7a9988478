//! How long a CDR (XCDR1) message really is, from its `ros2msg` definition, without decoding it.
//!
//! Fast DDS pads each payload on the wire to a multiple of 4 bytes and says how many bytes it
//! added in the encapsulation options, which RustDDS does not pass on. So that a recorded
//! message is byte for byte what the publisher serialized (what `rclpy.serialization` and
//! rosbags produce), the recorder walks the definition to find where the message ends and drops
//! the zero padding after it. Where the walk fails (no definition, a type it does not know,
//! data that does not fit), the message is kept as it came.

use std::collections::HashMap;

use crate::schema::split_definition;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Prim {
    /// Size (and alignment) in bytes.
    Fixed(usize),
    String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Base {
    Prim(Prim),
    Msg(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arity {
    One,
    Fixed(usize),
    /// Sequence (bounded or not): a u32 count, then the elements.
    Seq,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    base: Base,
    arity: Arity,
}

/// The field layout of a message type and every type it uses.
#[derive(Debug, Clone)]
pub struct Layout {
    root: String,
    types: HashMap<String, Vec<Field>>,
}

fn prim(name: &str) -> Option<Prim> {
    Some(match name {
        "bool" | "byte" | "char" | "int8" | "uint8" => Prim::Fixed(1),
        "int16" | "uint16" => Prim::Fixed(2),
        "int32" | "uint32" | "float32" => Prim::Fixed(4),
        "int64" | "uint64" | "float64" => Prim::Fixed(8),
        "string" => Prim::String,
        _ => return None,
    })
}

/// `pkg/msg/Type` or `pkg/Type` to `pkg/Type`.
fn key(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [p, "msg", n] => format!("{p}/{n}"),
        _ => name.to_string(),
    }
}

fn parse_fields(text: &str, package: &str) -> Result<Vec<Field>, String> {
    let mut fields = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut tokens = line.split_whitespace();
        let (Some(ty), Some(name)) = (tokens.next(), tokens.next()) else {
            return Err(format!("cannot read the field line {raw:?}"));
        };
        // Constants take no space in the message.
        if name.contains('=') || tokens.next().is_some_and(|t| t.starts_with('=')) {
            continue;
        }
        let (base_name, arity) = match ty.find('[') {
            Some(i) => {
                let inside = ty[i + 1..].trim_end_matches(']');
                let arity = if inside.is_empty() || inside.starts_with("<=") {
                    Arity::Seq
                } else {
                    Arity::Fixed(
                        inside
                            .parse()
                            .map_err(|_| format!("bad array size in {ty:?}"))?,
                    )
                };
                (&ty[..i], arity)
            }
            None => (ty, Arity::One),
        };
        // Bounded strings (`string<=10`) are strings.
        let base_name = base_name.split("<=").next().unwrap_or(base_name);
        if base_name == "wstring" {
            return Err("wstring is not walked".into());
        }
        let base = match prim(base_name) {
            Some(p) => Base::Prim(p),
            None if base_name == "Header" => Base::Msg("std_msgs/Header".into()),
            None if base_name.contains('/') => Base::Msg(key(base_name)),
            None => Base::Msg(format!("{package}/{base_name}")),
        };
        fields.push(Field { base, arity });
    }
    Ok(fields)
}

impl Layout {
    /// From a type name (`pkg/msg/Type`) and its `ros2msg` schema text (with dependencies).
    pub fn from_definition(type_name: &str, text: &str) -> Result<Self, String> {
        let mut types = HashMap::new();
        for (name, body) in split_definition(type_name, text) {
            let k = key(&name);
            let package = k.split('/').next().unwrap_or("").to_string();
            types.insert(k, parse_fields(body, &package)?);
        }
        let root = key(type_name);
        let layout = Layout { root, types };
        layout.check(&layout.root, 0)?;
        Ok(layout)
    }

    /// Every type used is defined, and there is no recursion.
    fn check(&self, t: &str, depth: usize) -> Result<(), String> {
        if depth > 64 {
            return Err("types nest too deep".into());
        }
        let fields = self
            .types
            .get(t)
            .ok_or_else(|| format!("no definition of {t}"))?;
        for f in fields {
            if let Base::Msg(m) = &f.base {
                self.check(m, depth + 1)?;
            }
        }
        Ok(())
    }

    /// The length of the serialized message `data` (with its 4-byte header) as the definition
    /// says, or None if the data does not fit the definition.
    pub fn serialized_len(&self, data: &[u8]) -> Option<usize> {
        if data.len() < 4 {
            return None;
        }
        let little = match data[1] {
            0x01 => true,
            0x00 => false,
            _ => return None,
        };
        let mut w = Walker {
            body: &data[4..],
            at: 0,
            little,
        };
        self.walk(&self.root, &mut w)?;
        Some(4 + w.at)
    }

    fn walk(&self, t: &str, w: &mut Walker<'_>) -> Option<()> {
        let fields = self.types.get(t)?;
        if fields.is_empty() {
            // An empty message carries one byte.
            return w.skip(1, 1);
        }
        for f in fields {
            let n = match f.arity {
                Arity::One => 1,
                Arity::Fixed(n) => n,
                Arity::Seq => w.u32()? as usize,
            };
            match &f.base {
                Base::Prim(Prim::Fixed(size)) => {
                    if n > 0 {
                        w.align(*size)?;
                        w.skip(size.checked_mul(n)?, 1)?;
                    }
                }
                Base::Prim(Prim::String) => {
                    for _ in 0..n {
                        let len = w.u32()? as usize;
                        w.skip(len, 1)?;
                    }
                }
                Base::Msg(m) => {
                    for _ in 0..n {
                        self.walk(m, w)?;
                    }
                }
            }
        }
        Some(())
    }
}

struct Walker<'a> {
    body: &'a [u8],
    at: usize,
    little: bool,
}

impl Walker<'_> {
    fn align(&mut self, to: usize) -> Option<()> {
        let pad = (to - self.at % to) % to;
        self.skip(pad, 1)
    }
    fn skip(&mut self, n: usize, _align: usize) -> Option<()> {
        let end = self.at.checked_add(n)?;
        if end > self.body.len() {
            return None;
        }
        self.at = end;
        Some(())
    }
    fn u32(&mut self) -> Option<u32> {
        self.align(4)?;
        let b: [u8; 4] = self.body.get(self.at..self.at + 4)?.try_into().ok()?;
        self.at += 4;
        Some(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }
}

/// `data` without the wire padding after the message: at most 3 zero bytes past where the
/// definition says the message ends. Anything else is returned whole.
pub fn trim_padding<'a>(layout: Option<&Layout>, data: &'a [u8]) -> &'a [u8] {
    let Some(layout) = layout else {
        return data;
    };
    match layout.serialized_len(data) {
        Some(n) if n <= data.len() && data.len() - n < 4 && data[n..].iter().all(|b| *b == 0) => {
            &data[..n]
        }
        _ => data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STRING: &str = "string data\n";
    const IMAGE: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
    const JOINT_STATE: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn strings_of_every_length_and_their_padding() {
        let l = Layout::from_definition("std_msgs/msg/String", STRING).unwrap();
        // rclpy.serialization.serialize_message(String(data="x" * i)), i = 0..3
        for (i, s) in [
            "000100000100000000",
            "00010000020000007800",
            "0001000003000000787800",
            "000100000400000078787800",
        ]
        .iter()
        .enumerate()
        {
            let exact = hex(s);
            assert_eq!(l.serialized_len(&exact), Some(exact.len()), "len {i}");
            let mut padded = exact.clone();
            while !(padded.len() - 4).is_multiple_of(4) {
                padded.push(0);
            }
            assert_eq!(trim_padding(Some(&l), &padded), &exact[..]);
        }
    }

    #[test]
    fn an_image_is_walked_past_its_data() {
        let l = Layout::from_definition("sensor_msgs/msg/Image", IMAGE).unwrap();
        // rclpy: Image(height=2, width=3, encoding="rgb8", step=9, data=bytes(range(19)))
        let exact = hex("000100000000000000000000010000000000000002000000030000000500000072676238000000000900000013000000000102030405060708090a0b0c0d0e0f101112");
        assert_eq!(l.serialized_len(&exact), Some(exact.len()));
        let mut padded = exact.clone();
        padded.push(0);
        assert_eq!(trim_padding(Some(&l), &padded), &exact[..]);
    }

    #[test]
    fn eight_byte_fields_align_to_eight() {
        let l = Layout::from_definition("sensor_msgs/msg/JointState", JOINT_STATE).unwrap();
        // rclpy: JointState(name=['a'], position=[1.0]); Fast CDR leaves its alignment bytes
        // uninitialised (f19128) and rclpy returned 8 more bytes after the message.
        let bytes = hex("0001000000000000000000000100000000f1912801000000020000006100000001000000000000000000f03f0000000000000000377f0000f00e002d");
        assert_eq!(l.serialized_len(&bytes), Some(52));
        // More than padding after the end: kept whole.
        assert_eq!(trim_padding(Some(&l), &bytes).len(), bytes.len());
        assert_eq!(trim_padding(Some(&l), &bytes[..52]).len(), 52);
    }

    #[test]
    fn what_does_not_fit_is_kept_whole() {
        let l = Layout::from_definition("std_msgs/msg/String", STRING).unwrap();
        // Length says 200 bytes, there are 3.
        let bad = hex("00010000c8000000787878");
        assert_eq!(l.serialized_len(&bad), None);
        assert_eq!(trim_padding(Some(&l), &bad), &bad[..]);
        // Non-zero bytes after the end are not padding.
        let odd = hex("0001000002000000780007");
        assert_eq!(trim_padding(Some(&l), &odd), &odd[..]);
        assert_eq!(trim_padding(None, &odd), &odd[..]);
    }

    #[test]
    fn constants_defaults_bounds_and_empty_messages() {
        let text = "int32 A=1\nint32 B = 2\nuint8 x 5\nstring<=4 s\nint16[2] a\nbuiltin_interfaces/Empty[] e\nbuiltin_interfaces/Empty one\n\
================================================================================\nMSG: builtin_interfaces/Empty\n";
        let l = Layout::from_definition("demo/msg/T", text).unwrap();
        // x, pad, s="ab\0" (len 3), pad, a[2], e count 0, one (1 byte)
        let mut d = vec![
            0, 1, 0, 0, 5, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0, 1, 0, 2, 0,
        ];
        d.extend_from_slice(&[0, 0, 0, 0, 0]);
        assert_eq!(l.serialized_len(&d), Some(d.len()));
    }

    #[test]
    fn a_type_without_definition_or_a_wstring_gives_no_layout() {
        assert!(Layout::from_definition("demo/msg/T", "other/Thing t\n").is_err());
        assert!(Layout::from_definition("demo/msg/T", "wstring w\n").is_err());
    }
}
