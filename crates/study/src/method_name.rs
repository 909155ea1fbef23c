//! An integrator by name, as scene files and a run's JSON spell it:
//! `verlet`, `verlet-plain` or `rk45` ([`Method::named`], [`Method::name`]);
//! read back, a name carries its method's default settings.

use hertzchain_integrate::Method;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serializer};

/// Writes the method's name.
pub fn serialize<S: Serializer>(m: &Method, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(m.name())
}

/// Reads a name into its method (default settings).
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
    let name = String::deserialize(d)?;
    Method::named(&name).ok_or_else(|| D::Error::unknown_variant(&name, &Method::NAMES))
}

/// The same for an optional method (reading only).
pub mod option {
    use super::*;

    /// Reads a name into its method, if given.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Method>, D::Error> {
        let name: Option<String> = Option::deserialize(d)?;
        name.map(|n| Method::named(&n).ok_or_else(|| D::Error::unknown_variant(&n, &Method::NAMES)))
            .transpose()
    }
}
