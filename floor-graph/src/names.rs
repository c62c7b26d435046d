//! Choices spelled as words: one table of names per enum, parsed and printed from it.
//!
//! A library enum that a user picks on a command line or in a configuration file (an
//! estimator, a pooling, a loss) implements [`core::str::FromStr`] and [`core::fmt::Display`]
//! through a [`Names`] table, so every front end parses into the library's own type and the
//! accepted words are listed once, next to the enum.

use core::fmt;

/// The words of an enum's values, in declaration order.
#[derive(Clone, Copy, Debug)]
pub struct Names<T: 'static> {
    /// What the value chooses, for messages ("estimator", "pooling").
    pub what: &'static str,
    /// Each value with its word.
    pub table: &'static [(&'static str, T)],
}

impl<T: Copy + PartialEq + Sync> Names<T> {
    /// The value spelled `word` (ASCII case ignored).
    ///
    /// # Errors
    /// [`UnknownName`] listing the accepted words.
    pub fn parse(&'static self, word: &str) -> Result<T, UnknownName> {
        self.table
            .iter()
            .find(|(name, _)| name.eq_ignore_ascii_case(word.trim()))
            .map(|&(_, value)| value)
            .ok_or(UnknownName {
                what: self.what,
                accepted: self,
            })
    }

    /// The word of `value` (`"?"` for a value missing from the table, which the tests of
    /// each table rule out).
    pub fn name(&self, value: T) -> &'static str {
        self.table
            .iter()
            .find(|&&(_, v)| v == value)
            .map_or("?", |&(name, _)| name)
    }

    /// The accepted words, in order.
    pub fn words(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.table.iter().map(|&(name, _)| name)
    }
}

/// A word that names no value of the enum.
#[derive(Clone, Copy)]
pub struct UnknownName {
    what: &'static str,
    accepted: &'static dyn Words,
}

impl UnknownName {
    /// What the word should have chosen ("estimator").
    pub fn what(&self) -> &'static str {
        self.what
    }
}

/// The accepted words of a [`Names`] table, whatever its value type.
trait Words: Sync {
    fn write(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result;
}

impl<T: Copy + PartialEq + Sync> Words for Names<T> {
    fn write(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, word) in self.words().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(word)?;
        }
        Ok(())
    }
}

impl fmt::Debug for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "UnknownName({self})")
    }
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "not a known {}; accepted: ", self.what)?;
        self.accepted.write(f)
    }
}

impl core::error::Error for UnknownName {}

/// `FromStr` and `Display` for an enum from its `NAMES: Names<Self>` constant.
#[macro_export]
macro_rules! named_enum {
    ($ty:ty) => {
        impl ::core::str::FromStr for $ty {
            type Err = $crate::names::UnknownName;
            fn from_str(s: &str) -> ::core::result::Result<Self, Self::Err> {
                <$ty>::NAMES.parse(s)
            }
        }
        impl ::core::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                f.write_str(<$ty>::NAMES.name(*self))
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    enum Fruit {
        Apple,
        Pear,
    }
    impl Fruit {
        const NAMES: Names<Self> = Names {
            what: "fruit",
            table: &[("apple", Self::Apple), ("pear", Self::Pear)],
        };
    }
    crate::named_enum!(Fruit);

    #[test]
    fn words_round_trip_and_unknown_words_list_the_accepted() {
        for &(word, value) in Fruit::NAMES.table {
            assert_eq!(word.parse::<Fruit>().unwrap(), value);
            assert_eq!(value.to_string(), word);
        }
        assert_eq!(" PEAR ".parse::<Fruit>().unwrap(), Fruit::Pear);
        let e = "plum".parse::<Fruit>().unwrap_err();
        assert_eq!(e.what(), "fruit");
        assert_eq!(e.to_string(), "not a known fruit; accepted: apple, pear");
    }
}
