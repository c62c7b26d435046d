//! Choices spelled as words: the enums a user picks on a command line or in a configuration
//! file (an estimator, a pooling, a loss) parse from and print as lower-case names.
//!
//! [`named_enum!`](crate::named_enum) writes, from one table of variants and names, the
//! enum's `NAMES` list, `as_str`, [`core::fmt::Display`] and [`core::str::FromStr`], so
//! every front end parses into the library's own type and the accepted words are written
//! once, next to the enum. A wrong word is a [`ParseNameError`] listing the accepted ones.

use core::fmt;

/// A word that is not one of a type's accepted names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParseNameError {
    what: &'static str,
    accepted: &'static [&'static str],
}

impl ParseNameError {
    /// The error for a value of `what` ("estimator") that is none of `accepted`.
    pub const fn new(what: &'static str, accepted: &'static [&'static str]) -> Self {
        Self { what, accepted }
    }

    /// What was being parsed: `estimator`, `pooling`, ...
    pub const fn what(&self) -> &'static str {
        self.what
    }

    /// The names that are accepted, in declaration order.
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

/// An enum whose values have names (implemented by [`named_enum!`](crate::named_enum)), for
/// code generic over such choices, such as a command line's value parser.
pub trait Named: Copy + core::str::FromStr<Err = ParseNameError> + 'static {
    /// The accepted names, in declaration order.
    const NAMES: &'static [&'static str];
}

/// Writes `NAMES`, `as_str`, `Display` and `FromStr` (exact, lower-case names) for an enum
/// from its table of variants and names:
///
/// ```
/// #[derive(Clone, Copy, Debug, PartialEq, Eq)]
/// enum Fruit {
///     Apple,
///     Pear,
/// }
/// floor_graph::named_enum!(Fruit, "fruit", [Apple => "apple", Pear => "pear"]);
///
/// assert_eq!("pear".parse::<Fruit>(), Ok(Fruit::Pear));
/// assert_eq!(Fruit::Apple.to_string(), "apple");
/// assert_eq!(Fruit::NAMES, ["apple", "pear"]);
/// assert_eq!(
///     "plum".parse::<Fruit>().unwrap_err().to_string(),
///     "unknown fruit; expected one of apple, pear"
/// );
/// ```
///
/// `as_str` matches every variant, so a variant added without a name does not compile.
#[macro_export]
macro_rules! named_enum {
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

        impl $crate::names::Named for $ty {
            const NAMES: &'static [&'static str] = <$ty>::NAMES;
        }

        impl ::core::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl ::core::str::FromStr for $ty {
            type Err = $crate::names::ParseNameError;

            /// One of `NAMES`, exactly (lower case).
            fn from_str(s: &str) -> ::core::result::Result<Self, Self::Err> {
                match s {
                    $($name => Ok(Self::$variant),)+
                    _ => Err($crate::names::ParseNameError::new($what, Self::NAMES)),
                }
            }
        }
    };
}
