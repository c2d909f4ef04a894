//! Robot logs into tagtwin's files: ROS 1 bags (format 2.0; chunks
//! uncompressed, bz2 or lz4), ROS 2 bags (sqlite3 `.db3` folders) and MCAP
//! files (chunked or not, zstd / lz4, with or without a summary), read front
//! to back so a file cut short still gives what came before the cut.
//!
//! - [`Bag::open`] tells the container by its content and [`Bag::scan`]
//!   delivers every message with its connection (topic, type, definition,
//!   encoding).
//! - [`known`] decodes the pose, TF, image and camera-info types; [`msgdef`]
//!   any type from the definition the log carries (RFID drivers' own reads).
//! - [`tf`] composes TF chains as tf2 does; [`import()`] puts it together
//!   for `tagtwin import ros`, and [`inspect()`] for `tagtwin inspect BAG`.
//!
//! ```no_run
//! use tagtwin_rosbag::{Bag, ImportOptions};
//! let bag = Bag::open("run.bag")?;
//! let opts = ImportOptions { pose_topic: Some("/slam/pose".into()), ..Default::default() };
//! let imported = tagtwin_rosbag::import(&bag, &opts, "out".as_ref())?;
//! println!("{} poses", imported.poses.map_or(0, |p| p.rows.len()));
//! # Ok::<(), tagtwin_rosbag::BagError>(())
//! ```

pub mod bag;
pub mod cdr_write;
pub mod error;
pub mod euroc;
pub mod images;
pub mod import;
pub mod inspect;
pub mod known;
pub mod mcap_file;
#[cfg(feature = "mcap")]
pub mod mcap_write;
pub mod msgdef;
pub mod reads;
pub mod ros1;
pub mod ros1_write;
pub mod ros2;
mod stream;
pub mod tf;
pub mod wire;
pub mod write;

pub use bag::{Bag, Connection, Container, Cut, ScanEnd};
pub use error::BagError;
pub use import::{CameraPose, ImportOptions, Imported, OnCut, Poses, collect, import};
pub use inspect::{Inspection, inspect};
pub use reads::ReadsMap;
pub use wire::Encoding;
