#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod bag;
pub mod cdr;
pub mod convert;
pub mod image;
pub mod msg;

pub use bag::{BagError, BagWriter, read_bag};
pub use cdr::CdrError;
pub use convert::{ConvertError, fix_to_pose_msg, map_odom_tf, map_to_odom};
pub use image::{GreyImage, ImageError, image_to_grey};
pub use msg::Message;
