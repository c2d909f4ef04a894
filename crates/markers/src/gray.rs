//! 8-bit grayscale images: [`tagtwin_core::GrayImage`], re-exported.

pub use tagtwin_core::GrayImage;
