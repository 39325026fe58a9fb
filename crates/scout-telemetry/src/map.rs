//! The map message of the dashboard (`{"type":"map"}` on `/ws`): the planner's rolling map
//! as a grey image, sent when the planner publishes a new one (about once a second), apart
//! from the state frames.
//!
//! The state goes out at 15 Hz and must stay small; the map is one byte per cell (160 000
//! at the default 20 m and 5 cm), so it travels on its own, at its own rate, and a client
//! that is slow skips maps the way it skips states. The cells are base64 text: one JSON
//! text frame like every other message, a third larger than the raw bytes, and `atob` in
//! the page reads it back.

use scout_types::plan::MapImage;
use serde::{Deserialize, Serialize};

/// One map message. Field names are the wire schema; see `docs/telemetry.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapMessage {
    /// Always `"map"`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Cell side, m.
    pub cell_m: f64,
    /// Odometry-frame position of the lower-left corner of the first cell, m.
    pub origin: [f64; 2],
    /// The cells, row by row from the lowest y, base64 (standard alphabet, padded). 0 is
    /// free, 255 occupied, 128 never seen.
    pub cells_b64: String,
}

impl MapMessage {
    pub fn new(image: &MapImage) -> Self {
        Self {
            kind: "map".into(),
            width: image.width,
            height: image.height,
            cell_m: image.cell_m,
            origin: image.origin,
            cells_b64: base64(&image.cells),
        }
    }
}

/// Standard base64 with padding (RFC 4648), what `atob` reads.
pub fn base64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (raw, encoded) in cases {
            assert_eq!(base64(raw.as_bytes()), encoded, "{raw}");
        }
        assert_eq!(base64(&[0, 128, 255]), "AID/");
    }

    #[test]
    fn the_message_carries_the_image() {
        let img = MapImage {
            width: 2,
            height: 2,
            cell_m: 0.05,
            origin: [-0.05, -0.05],
            cells: vec![0, 128, 255, 128],
        };
        let v = serde_json::to_value(MapMessage::new(&img)).unwrap_or_default();
        assert_eq!(v["type"], "map");
        assert_eq!(
            (v["width"].as_u64(), v["height"].as_u64()),
            (Some(2), Some(2))
        );
        assert_eq!(v["origin"], serde_json::json!([-0.05, -0.05]));
        assert_eq!(v["cells_b64"], "AID/gA==");
    }
}
