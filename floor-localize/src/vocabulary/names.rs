//! The lower-case names of the configuration's enums (as the command line writes them), by
//! floor-graph's `named_enum!`: `Display` writes them, `FromStr` parses them, `NAMES` lists
//! them in order.

use super::config::{EstimatorKind, PositionKind, RetrievalKind};

floor_graph::named_enum!(EstimatorKind, "estimator", [
    Auto => "auto",
    Rigid => "rigid",
    Similarity => "similarity",
    Homography => "homography",
]);
floor_graph::named_enum!(PositionKind, "position mode", [Projected => "projected", Paper => "paper"]);
floor_graph::named_enum!(RetrievalKind, "retrieval strategy", [Embedding => "embedding", Voting => "voting"]);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vocabulary::config::{FeatureVoting, Strategy};
    use core::fmt;
    use core::str::FromStr;
    use floor_graph::names::ParseNameError;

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
