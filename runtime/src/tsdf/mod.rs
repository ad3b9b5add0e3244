//! The project's sparse TSDF file format (`.tsdf`).

mod tsdf_file;

pub use tsdf_file::{
    TSDF_MAGIC, TSDF_VERSION, TsdfFile, TsdfFileError, TsdfHeader, decode_tsdf, encode_tsdf, read_tsdf, read_tsdf_header,
    write_tsdf,
};
