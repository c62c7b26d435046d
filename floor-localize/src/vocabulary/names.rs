//! The lower-case names of the configuration's enums (as the command line writes them):
//! `Display` writes them, `FromStr` parses them, `NAMES` lists them in order.

use core::fmt;
use core::str::FromStr;

use super::config::{EstimatorKind, PositionKind, RetrievalKind};

/// A name that is not one of a type's accepted names ([`EstimatorKind::NAMES`],
/// [`PositionKind::NAMES`], [`RetrievalKind::NAMES`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParseNameError {
    what: &'static str,
    accepted: &'static [&'static str],
}

impl ParseNameError {
    /// What was being parsed: `estimator`, `position mode` or `retrieval strategy`.
    pub const fn what(&self) -> &'static str {
        self.what
    }

    /// The names that are accepted.
    pub const fn accepted(&self) -> &'static [&'static str] {
        self.accepted
    }
}

impl fmt::Display for ParseNameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {}; expected one of ", self.what)?;
        for (i, name) in self.accepted.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(name)?;
        }
        Ok(())
    }
}

impl core::error::Error for ParseNameError {}

/// Writes `NAMES`, `as_str`, `Display` and `FromStr` for an enum from its variant-name table.
macro_rules! names {
    ($ty:ty, $what:literal, [$($variant:ident => $name:literal),+ $(,)?]) => {
        impl $ty {
            /// The accepted names, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// The lower-case name.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $(Self::$variant => $name),+
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $ty {
            type Err = ParseNameError;

            /// One of `NAMES`, exactly (lower case).
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok(Self::$variant),)+
                    _ => Err(ParseNameError {
                        what: $what,
                        accepted: Self::NAMES,
                    }),
                }
            }
        }
    };
}

names!(EstimatorKind, "estimator", [
    Auto => "auto",
    Rigid => "rigid",
    Similarity => "similarity",
    Homography => "homography",
]);
names!(PositionKind, "position mode", [Projected => "projected", Paper => "paper"]);
names!(RetrievalKind, "retrieval strategy", [Embedding => "embedding", Voting => "voting"]);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vocabulary::config::{FeatureVoting, Strategy};

    fn round_trip<T>(variants: &[T])
    where
        T: Copy + fmt::Debug + PartialEq + fmt::Display + FromStr<Err = ParseNameError>,
    {
        let names: Vec<String> = variants.iter().map(ToString::to_string).collect();
        for (&variant, name) in variants.iter().zip(&names) {
            assert_eq!(name.parse::<T>(), Ok(variant), "{name}");
        }
        // Every variant is listed, once, in order.
        let accepted = "".parse::<T>().unwrap_err().accepted();
        assert_eq!(accepted, names.as_slice());
    }

    #[test]
    fn every_name_round_trips() {
        use EstimatorKind::*;
        round_trip(&[Auto, Rigid, Similarity, Homography]);
        round_trip(&[PositionKind::Projected, PositionKind::Paper]);
        round_trip(&[RetrievalKind::Embedding, RetrievalKind::Voting]);
        assert_eq!(
            EstimatorKind::NAMES,
            ["auto", "rigid", "similarity", "homography"]
        );
        assert_eq!(PositionKind::NAMES, ["projected", "paper"]);
        assert_eq!(RetrievalKind::NAMES, ["embedding", "voting"]);
    }

    #[test]
    fn other_names_are_refused_with_the_accepted_ones() {
        for bad in ["", "Rigid", "affine", " auto", "auto "] {
            let e = bad.parse::<EstimatorKind>().unwrap_err();
            assert_eq!(e.what(), "estimator");
            assert_eq!(e.accepted(), EstimatorKind::NAMES);
            assert_eq!(
                e.to_string(),
                "unknown estimator; expected one of auto, rigid, similarity, homography"
            );
        }
        assert_eq!(
            "neighbour".parse::<PositionKind>().unwrap_err().to_string(),
            "unknown position mode; expected one of projected, paper"
        );
        assert_eq!(
            "baseline".parse::<RetrievalKind>().unwrap_err().to_string(),
            "unknown retrieval strategy; expected one of embedding, voting"
        );
    }

    #[test]
    fn kinds_convert_to_the_library_types() {
        use floor_pose::PositionMode;
        assert_eq!(
            PositionMode::from(PositionKind::Paper),
            PositionMode::Neighbour
        );
        assert_eq!(
            PositionKind::from(PositionMode::Projected),
            PositionKind::Projected
        );
        assert_eq!(
            Strategy::from(RetrievalKind::Voting),
            Strategy::Voting(FeatureVoting::default())
        );
        assert_eq!(
            Strategy::from(RetrievalKind::Embedding),
            Strategy::Embedding { probes: None }
        );
    }
}
