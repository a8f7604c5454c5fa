#![doc = include_str!("../README.md")]

pub mod crc64;
pub mod finger;
pub mod hand;
pub mod message;
pub mod server;

pub use server::{FrameMessages, Server, ServerConfig, ServerStats};
