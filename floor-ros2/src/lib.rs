#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod cdr;
pub mod convert;
pub mod image;
pub mod msg;

pub use cdr::CdrError;
pub use convert::{ConvertError, fix_to_pose_msg, map_odom_tf, map_to_odom};
pub use image::{GreyImage, ImageError, image_to_grey};
pub use msg::Message;
