//! Flags that choose a library value by its word: the words come from the library's own
//! [`Names`] table, so `--help` lists them and a wrong word is a usage error naming them.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use floor_graph::names::{Names, UnknownName};

/// A value parser for the enum whose words `names` holds.
pub fn choice<T>(names: &'static Names<T>) -> impl TypedValueParser<Value = T>
where
    T: Copy + PartialEq + Send + Sync + 'static,
{
    PossibleValuesParser::new(names.words().collect::<Vec<_>>())
        .try_map(move |word| names.parse(&word).map_err(|e: UnknownName| e.to_string()))
}
