//! Run I/O, the bottom layer the others write through: checkpoint files (sections, CRC, atomic
//! writes, saved generator states), the names of a run folder's files, TensorBoard event files
//! and evaluation videos. It imports nothing of pbrl but its errors.

pub mod checkpoint;
pub mod files;
pub mod tensorboard;
pub mod video;
