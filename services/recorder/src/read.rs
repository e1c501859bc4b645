//! Reading a recording's messages back, in either encoding the recorder writes: CDR (each
//! message's shared-memory bytes after the encapsulation header) or JSON.
//!
//! A channel of a wire type names its type in the metadata key `iceoryx2.type_name`; a
//! message is decoded only into the type of that name, so a recording of another version of
//! a type is refused, not misread.

use ipc_types::{CDR_LE_HEADER, Payload, Topic, TopicVisitor};
use serde_json::Value;

/// Why a message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The channel is not of the wire type asked for (or names none).
    #[error("{topic}: recorded as {recorded}, not {wanted}")]
    WrongType {
        /// The channel's topic.
        topic: String,
        /// The type name the channel records.
        recorded: String,
        /// The type asked for.
        wanted: &'static str,
    },
    /// The message encoding is neither `cdr` nor `json`.
    #[error("{topic}: message encoding '{encoding}' is not cdr or json")]
    Encoding {
        /// The channel's topic.
        topic: String,
        /// Its message encoding.
        encoding: String,
    },
    /// The bytes are not a message of the type.
    #[error("{topic}: {reason}")]
    Malformed {
        /// The channel's topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
}

/// The wire type name a channel records (`iceoryx2.type_name`), if any.
pub fn type_name<'a>(channel: &'a mcap::Channel<'_>) -> Option<&'a str> {
    channel
        .metadata
        .get("iceoryx2.type_name")
        .map(String::as_str)
}

/// The message `m` as the wire type `T`.
pub fn decode<T: Payload>(m: &mcap::Message) -> Result<T, DecodeError> {
    let topic = || m.channel.topic.clone();
    let recorded = type_name(&m.channel).unwrap_or("no wire type");
    if recorded != T::wire_name() {
        return Err(DecodeError::WrongType {
            topic: topic(),
            recorded: recorded.into(),
            wanted: T::wire_name(),
        });
    }
    decode_data(&m.channel.topic, &m.channel.message_encoding, &m.data)
}

/// Bytes of a message of `encoding` as `T`.
pub fn decode_data<T: Payload>(topic: &str, encoding: &str, data: &[u8]) -> Result<T, DecodeError> {
    let malformed = |reason: String| DecodeError::Malformed {
        topic: topic.into(),
        reason,
    };
    match encoding {
        "cdr" => {
            let (header, body) = data.split_at_checked(4).ok_or_else(|| {
                malformed(format!("{} bytes: no CDR encapsulation header", data.len()))
            })?;
            if header != CDR_LE_HEADER {
                return Err(malformed(format!(
                    "CDR encapsulation {header:02x?} is not little-endian plain CDR {CDR_LE_HEADER:02x?}"
                )));
            }
            T::from_wire_bytes(body).ok_or_else(|| {
                malformed(format!(
                    "{} bytes of CDR, {} has {}",
                    body.len(),
                    T::wire_name(),
                    size_of::<T>()
                ))
            })
        }
        "json" => serde_json::from_slice(data).map_err(|e| malformed(format!("JSON: {e}"))),
        other => Err(DecodeError::Encoding {
            topic: topic.into(),
            encoding: other.into(),
        }),
    }
}

/// The message `m` as JSON, whatever its encoding: a wire type's message decoded into its
/// type (by the channel's type name) and written as the JSON recorder writes it; a JSON
/// message (the derived `/tf` and `/rotors`) as it is.
pub fn to_json(m: &mcap::Message) -> Result<Value, DecodeError> {
    if m.channel.message_encoding == "json" {
        return serde_json::from_slice(&m.data).map_err(|e| DecodeError::Malformed {
            topic: m.channel.topic.clone(),
            reason: format!("JSON: {e}"),
        });
    }
    struct ToJson<'a> {
        m: &'a mcap::Message<'a>,
        name: &'a str,
        out: Option<Result<Value, DecodeError>>,
    }
    impl TopicVisitor for ToJson<'_> {
        type Error = std::convert::Infallible;
        fn visit<T: Payload>(&mut self, _: Topic) -> Result<(), Self::Error> {
            if self.out.is_none() && T::wire_name() == self.name {
                self.out = Some(
                    decode::<T>(self.m).map(|v| serde_json::to_value(v).unwrap_or(Value::Null)),
                );
            }
            Ok(())
        }
    }
    let name = type_name(&m.channel).unwrap_or("");
    let mut v = ToJson { m, name, out: None };
    let Ok(()) = ipc_types::visit_topics(&mut v);
    v.out.unwrap_or_else(|| {
        Err(DecodeError::Malformed {
            topic: m.channel.topic.clone(),
            reason: format!("type '{name}' is not one this build knows"),
        })
    })
}
