//! The state layer: the particle store, its column table and the snapshot type that files
//! hold. It sits below `engine`, `parallel` and `io`, which all use it and none of which
//! it knows.

pub mod column;
pub mod snapshot;
pub mod store;

pub use column::{Column, Flat};
pub use snapshot::{Equilibrium, Header, PairHistory, SideOutputs, Snapshot, SnapshotView};
pub use store::{ColumnInfo, Ghost, Kind, Store, COLUMNS, N_WALLS};
