//! Flags that choose a library value by its name: the names come from the library's own
//! `NAMES` list (floor-graph's `named_enum!`), so `--help` lists them and a wrong word is a
//! usage error naming them.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use floor_graph::names::Named;

/// A value parser for the named enum `T`: `value_parser = choice::<T>()`.
pub fn choice<T: Named + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::NAMES).try_map(|word| word.parse::<T>())
}
