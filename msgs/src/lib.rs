//! Rust types of the `crl_msgs` ROS 2 interface package, generated at build time
//! (see `build.rs`) from the same `msg/`, `srv/` and `action/` files colcon builds,
//! plus the standard interfaces they use (`deps/`: builtin_interfaces, std_msgs,
//! geometry_msgs, sensor_msgs).
//!
//! Every type implements [`RosMessage`]: its ROS 2 name (`crl_msgs/msg/Observation`),
//! its DDS name (`crl_msgs::msg::dds_::Observation_`) and its full `ros2msg`
//! definition (what MCAP and rosbag2 store as the schema). [`to_cdr`] and
//! [`from_cdr`] give the bytes a ROS 2 peer sends: a 4-byte encapsulation header
//! followed by little-endian CDR.

include!(concat!(env!("OUT_DIR"), "/generated.rs"));

/// Serde of `uint8[]` / `byte[]` fields (`Vec<u8>`) as one byte string.
///
/// CDR writes a byte string exactly as it writes a sequence of octets (a u32
/// element count, then the bytes), so the wire format is unchanged; but
/// serde's default element-by-element path costs a call per byte, which made
/// the 1 MB chunks of a bulk transfer slow to encode and decode. Formats
/// without byte strings (JSON) still read a sequence of numbers.
pub mod octets {
    use serde::de::{Error, SeqAccess, Visitor};

    /// Writes the bytes as one byte string.
    pub fn serialize<S: serde::Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(bytes)
    }

    /// Reads a byte string (or a sequence of bytes).
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        d.deserialize_byte_buf(Octets)
    }

    struct Octets;

    impl<'de> Visitor<'de> for Octets {
        type Value = Vec<u8>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a sequence of octets")
        }

        fn visit_bytes<E: Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
            Ok(v.to_vec())
        }

        fn visit_byte_buf<E: Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
            Ok(v)
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<u8>, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
            while let Some(b) = seq.next_element()? {
                out.push(b);
            }
            Ok(out)
        }
    }
}

/// A ROS 2 interface type.
pub trait RosMessage: serde::Serialize + serde::de::DeserializeOwned {
    /// `pkg/msg/Type` (or `pkg/srv/Type_Request`, `pkg/action/Type_Goal`).
    const TYPE_NAME: &'static str;
    /// The DDS type name ROS 2 uses on the wire: `pkg::msg::dds_::Type_`.
    const DDS_TYPE_NAME: &'static str;
    /// The `ros2msg` definition with every nested definition appended.
    const DEFINITION: &'static str;
    /// The REP-2011 type hash (`RIHS01_` + 64 hex digits) of the definition,
    /// as rosidl computes it (what Jazzy's endpoints and bags carry).
    const TYPE_HASH: &'static str;
}

/// The type hash of a generated type, by its ROS 2 name (`pkg/msg/Type`).
pub fn type_hash(type_name: &str) -> Option<&'static str> {
    ALL_TYPE_HASHES.iter().find(|(n, _)| *n == type_name).map(|(_, h)| *h)
}

/// Errors of CDR encoding and decoding.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("CDR payload of {0} bytes is shorter than the 4-byte encapsulation header")]
    Short(usize),
    #[error("unsupported CDR encapsulation {0:#06x} (expected CDR_LE 0x0001 or CDR_BE 0x0000)")]
    Encapsulation(u16),
    #[error("CDR: {0}")]
    Cdr(String),
}

/// CDR little-endian encapsulation identifier.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Serialises a message as a ROS 2 peer does: encapsulation header + CDR (LE).
pub fn to_cdr<T: RosMessage>(msg: &T) -> Result<Vec<u8>, Error> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(msg).map_err(|e| Error::Cdr(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Parses encapsulated CDR bytes (little- or big-endian).
pub fn from_cdr<T: RosMessage>(bytes: &[u8]) -> Result<T, Error> {
    if bytes.len() < 4 {
        return Err(Error::Short(bytes.len()));
    }
    let kind = u16::from_be_bytes([bytes[0], bytes[1]]);
    let body = &bytes[4..];
    let value = match kind {
        0x0001 => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        0x0000 => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        other => return Err(Error::Encapsulation(other)),
    };
    value.map(|(v, _)| v).map_err(|e| Error::Cdr(e.to_string()))
}

/// The full definition of a type by its ROS 2 name (`crl_msgs/msg/Observation`
/// or `crl_msgs/Observation`), for schema registries.
pub fn definition(type_name: &str) -> Option<&'static str> {
    ALL_TYPES.iter().find(|(n, _, _)| *n == type_name || n.replacen("/msg/", "/", 1) == type_name).map(|(_, _, d)| *d)
}
