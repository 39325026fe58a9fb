//! The numbers of a config as its typed fields hold them, by dotted key (`robot.length_m`).
//!
//! The range check needs the `f64` itself. A JSON tree will not do: `serde_json` writes a NaN
//! or an infinity as `null`, so a check on it never sees them and `robot.length_m = nan`
//! passes. This serializer visits the fields and records every number leaf, integers
//! included, as the `f64` it is; strings, booleans, enum variants and sequences are skipped
//! (no [`ParamSpec`](super::ParamSpec) is about them).

use serde::Serialize;
use serde::ser::{self, Serializer};
use std::fmt;

/// Every number leaf of `value`, as `(section.field, value)` in field order.
pub(super) fn numbers<T: Serialize + ?Sized>(value: &T) -> Vec<(String, f64)> {
    let mut numbers = Numbers::default();
    // `fmt::Error` is only the trait's error type: nothing here fails but an `i128` leaf,
    // which no config has; the leaves recorded before it are kept either way.
    let _ = value.serialize(&mut numbers);
    numbers.out
}

/// The number at `key` in `value`.
pub(super) fn number<T: Serialize + ?Sized>(value: &T, key: &str) -> Option<f64> {
    numbers(value)
        .into_iter()
        .find_map(|(k, v)| (k == key).then_some(v))
}

#[derive(Debug, Default)]
struct Numbers {
    /// The field names from the root to the value being serialized.
    path: Vec<&'static str>,
    out: Vec<(String, f64)>,
}

impl Numbers {
    fn record(&mut self, v: f64) -> Result<(), fmt::Error> {
        self.out.push((self.path.join("."), v));
        Ok(())
    }
}

impl Serializer for &mut Numbers {
    type Ok = ();
    type Error = fmt::Error;
    type SerializeSeq = Skip;
    type SerializeTuple = Skip;
    type SerializeTupleStruct = Skip;
    type SerializeTupleVariant = Skip;
    type SerializeMap = Skip;
    type SerializeStruct = Self;
    type SerializeStructVariant = Skip;

    fn serialize_bool(self, _: bool) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_i8(self, v: i8) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_i16(self, v: i16) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_i32(self, v: i32) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_i64(self, v: i64) -> Result<(), fmt::Error> {
        self.record(v as f64)
    }
    fn serialize_u8(self, v: u8) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_u16(self, v: u16) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_u32(self, v: u32) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_u64(self, v: u64) -> Result<(), fmt::Error> {
        self.record(v as f64)
    }
    fn serialize_f32(self, v: f32) -> Result<(), fmt::Error> {
        self.record(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<(), fmt::Error> {
        self.record(v)
    }
    fn serialize_char(self, _: char) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_str(self, _: &str) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_none(self) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), fmt::Error> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), fmt::Error> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Skip, fmt::Error> {
        Ok(Skip)
    }
    fn serialize_tuple(self, _: usize) -> Result<Skip, fmt::Error> {
        Ok(Skip)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Skip, fmt::Error> {
        Ok(Skip)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Skip, fmt::Error> {
        Ok(Skip)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Skip, fmt::Error> {
        Ok(Skip)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, fmt::Error> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Skip, fmt::Error> {
        Ok(Skip)
    }
}

impl ser::SerializeStruct for &mut Numbers {
    type Ok = ();
    type Error = fmt::Error;

    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), fmt::Error> {
        self.path.push(key);
        let done = value.serialize(&mut **self);
        self.path.pop();
        done
    }

    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

/// A value that holds no parameter: its parts are not visited.
#[derive(Debug)]
struct Skip;

impl ser::SerializeSeq for Skip {
    type Ok = ();
    type Error = fmt::Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

impl ser::SerializeTuple for Skip {
    type Ok = ();
    type Error = fmt::Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

impl ser::SerializeTupleStruct for Skip {
    type Ok = ();
    type Error = fmt::Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

impl ser::SerializeTupleVariant for Skip {
    type Ok = ();
    type Error = fmt::Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

impl ser::SerializeMap for Skip {
    type Ok = ();
    type Error = fmt::Error;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, _: &T) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

impl ser::SerializeStructVariant for Skip {
    type Ok = ();
    type Error = fmt::Error;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        _: &'static str,
        _: &T,
    ) -> Result<(), fmt::Error> {
        Ok(())
    }
    fn end(self) -> Result<(), fmt::Error> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn non_finite_numbers_are_kept() {
        let mut c = Config::default();
        c.robot.length_m = f64::NAN;
        c.arm.backoff_initial_s = f64::INFINITY;
        c.gps.max_fix_age_s = f64::NEG_INFINITY;
        assert!(number(&c, "robot.length_m").is_some_and(f64::is_nan));
        assert_eq!(number(&c, "arm.backoff_initial_s"), Some(f64::INFINITY));
        assert_eq!(number(&c, "gps.max_fix_age_s"), Some(f64::NEG_INFINITY));
    }

    #[test]
    fn integers_are_numbers_and_other_leaves_are_skipped() {
        let c = Config::default();
        assert_eq!(number(&c, "arm.drive_ttl_ms"), Some(250.0));
        assert_eq!(number(&c, "laser.transport"), None);
        assert_eq!(number(&c, "laser.tcp_addr"), None);
        assert_eq!(number(&c, "safety.hysteresis"), None);
    }

    #[test]
    fn every_number_of_the_json_tree_is_found_with_the_same_value() {
        let c = Config::default();
        let tree = serde_json::to_value(&c).unwrap_or_default();
        let found = numbers(&c);
        let mut in_json = 0;
        for (section, fields) in tree.as_object().into_iter().flatten() {
            for (field, v) in fields.as_object().into_iter().flatten() {
                if let Some(v) = v.as_f64() {
                    in_json += 1;
                    let key = format!("{section}.{field}");
                    assert_eq!(number(&c, &key), Some(v), "{key}");
                }
            }
        }
        assert_eq!(found.len(), in_json);
    }
}
