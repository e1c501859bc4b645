//! rmw_zenoh's conventions: the data keys, the liveliness tokens that put a node and its
//! endpoints in the ROS 2 graph, the QoS string of those tokens, and the attachment of each
//! sample.
//!
//! As rmw_zenoh's design document gives them for its releases of Jazzy, Kilted and Rolling
//! (zenoh-ros2-sdk and ros-z follow the same):
//! - data: `<domain>/<topic without its leading />/<DDS type>/<RIHS01 hash>`;
//! - a node's token: `@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>`;
//! - an endpoint's: `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<MP|MS>/<enclave>/<namespace>/<node>/<topic>/<DDS type>/<hash>/<qos>`,
//!   names with `/` made `%` (an empty namespace `%`);
//! - the attachment: the sequence number (i64), the source timestamp (i64 ns, system time)
//!   and the publisher's GID (16 bytes, its length before it as one byte), little-endian.
//!
//! (Humble's rmw_zenoh, a backport, and the design of 2024 before Jazzy's release had no
//! session/entity ids in the tokens and `TypeHashNotSupported` in place of a hash.)

/// The liveliness tokens' key space.
pub const ADMIN: &str = "@ros2_lv";

/// `/` made `%`; an empty name or `/` alone is `%`.
pub fn mangle(name: &str) -> String {
    match name {
        "" | "/" => "%".into(),
        n => n.replace('/', "%"),
    }
}

/// The data key of `topic` (a full name, `/fs_run/odom`).
pub fn topic_key(domain: u32, topic: &str, dds_type: &str, hash: &str) -> String {
    format!(
        "{domain}/{}/{dds_type}/{hash}",
        topic.trim_start_matches('/')
    )
}

/// The node `name` in namespace `ns`, of session `zid`.
pub struct Node<'a> {
    /// The domain.
    pub domain: u32,
    /// The Zenoh session's id.
    pub zid: &'a str,
    /// The node's id in its session.
    pub id: u32,
    /// Its namespace (`/fs_run`).
    pub ns: &'a str,
    /// Its name.
    pub name: &'a str,
}

impl Node<'_> {
    /// The node's token.
    pub fn token(&self) -> String {
        format!(
            "{ADMIN}/{}/{}/{}/{}/NN/%/{}/{}",
            self.domain,
            self.zid,
            self.id,
            self.id,
            mangle(self.ns),
            mangle(self.name)
        )
    }

    /// The token of its publisher (`publisher` true) or subscription `entity` of `topic`.
    pub fn endpoint_token(
        &self,
        entity: u32,
        publisher: bool,
        topic: &str,
        dds_type: &str,
        hash: &str,
    ) -> String {
        format!(
            "{ADMIN}/{}/{}/{}/{entity}/{}/%/{}/{}/{}/{dds_type}/{hash}/{QOS_DEFAULT}",
            self.domain,
            self.zid,
            self.id,
            if publisher { "MP" } else { "MS" },
            mangle(self.ns),
            mangle(self.name),
            mangle(topic)
        )
    }
}

/// rmw_zenoh's QoS string of ROS 2's default profile (reliable, volatile, keep last 10, no
/// deadline, lifespan or liveliness lease): every field at its default is empty.
pub const QOS_DEFAULT: &str = "::,10:,:,:,,";

/// A sample's attachment.
pub fn attachment(seq: i64, source_ns: i64, gid: &[u8; 16]) -> Vec<u8> {
    let mut b = Vec::with_capacity(33);
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&source_ns.to_le_bytes());
    b.push(16);
    b.extend_from_slice(gid);
    b
}

/// The parts of a token: its kind (`NN`, `MP`, ...), the session's id, the topic (for an
/// endpoint, demangled); `None` for a key that is not one.
pub fn parse_token(key: &str) -> Option<(String, String, Option<String>)> {
    let p: Vec<&str> = key.split('/').collect();
    if p.len() < 9 || p[0] != ADMIN {
        return None;
    }
    let topic = p.get(9).map(|t| t.replace('%', "/"));
    Some((p[5].to_string(), p[2].to_string(), topic))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_tokens_by_hand() {
        let n = Node {
            domain: 0,
            zid: "abc",
            id: 0,
            ns: "/fs_r1",
            name: "flightstack",
        };
        assert_eq!(n.token(), "@ros2_lv/0/abc/0/0/NN/%/%fs_r1/flightstack");
        let t = n.endpoint_token(
            3,
            true,
            "/fs_r1/odom",
            "nav_msgs::msg::dds_::Odometry_",
            "RIHS01_x",
        );
        assert_eq!(
            t,
            "@ros2_lv/0/abc/0/3/MP/%/%fs_r1/flightstack/%fs_r1%odom/nav_msgs::msg::dds_::Odometry_/RIHS01_x/::,10:,:,:,,"
        );
        assert_eq!(
            parse_token(&t),
            Some(("MP".into(), "abc".into(), Some("/fs_r1/odom".into())))
        );
        assert_eq!(
            topic_key(7, "/tf", "tf2_msgs::msg::dds_::TFMessage_", "RIHS01_y"),
            "7/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_y"
        );
        let a = attachment(5, -1, &[9; 16]);
        assert_eq!(a.len(), 33);
        assert_eq!(&a[..8], &5i64.to_le_bytes());
        assert_eq!(a[16], 16);
    }
}
