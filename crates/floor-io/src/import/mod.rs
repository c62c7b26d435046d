//! Importers from other datasets into the dataset folder.
