//! serde adapters: JSON has no NaN, and `serde_json` writes a non-finite `f64` as `null`;
//! these read `null` back as NaN, so that a stored result with a missing value (an
//! entropy of too few points) loads instead of failing.

use serde::{Deserialize, Deserializer, Serializer};

/// `#[serde(with = "crate::nan_as_null")]` on an `f64`.
pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(*v)
}

/// Reads a number, or `null` as NaN.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The same for a map of numbers.
pub mod map {
    use std::collections::BTreeMap;

    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes the map (non-finite values as `null`).
    pub fn serialize<S: Serializer>(m: &BTreeMap<String, f64>, s: S) -> Result<S::Ok, S::Error> {
        m.serialize(s)
    }

    /// Reads the map, `null` values as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
        let m = BTreeMap::<String, Option<f64>>::deserialize(d)?;
        Ok(m.into_iter()
            .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize)]
    struct S {
        #[serde(with = "super")]
        x: f64,
    }

    #[test]
    fn nan_round_trips_through_null() {
        let j = serde_json::to_string(&S { x: f64::NAN }).unwrap();
        assert_eq!(j, r#"{"x":null}"#);
        assert!(serde_json::from_str::<S>(&j).unwrap().x.is_nan());
        let j = serde_json::to_string(&S { x: 0.1 + 0.2 }).unwrap();
        assert_eq!(serde_json::from_str::<S>(&j).unwrap().x, 0.1 + 0.2);
    }
}
