#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod config;
pub mod dds;
mod handler;
mod localize;
mod node;

pub use config::NodeConfig;
pub use dds::{Network, Qos, TransportError};
pub use handler::Stats;
pub use localize::{Fix, Localize, Prior};
pub use node::{Node, NodeError, run};
