//! Reading typed fields out of an HDF5 file with errors that name the file and the field.

use crate::file_error::DataFileError;
use hdf5_pure::{DType, File, Group};
use std::path::{Path, PathBuf};

/// An open HDF5 file and its path, for messages.
pub(crate) struct H5File {
    pub path: PathBuf,
    pub file: File,
}

impl H5File {
    /// Opens (reads whole into memory: kitchen files are tens of MB at most).
    pub fn open(path: &Path) -> Result<Self, DataFileError> {
        if !path.is_file() {
            return Err(DataFileError::Open { path: path.into(), detail: "no such file".into() });
        }
        let file = File::open(path).map_err(|e| DataFileError::Open { path: path.into(), detail: e.to_string() })?;
        Ok(Self { path: path.into(), file })
    }

    /// The group at `group` ("" = root).
    pub fn group(&self, group: &str) -> Result<Group, DataFileError> {
        if group.is_empty() {
            return Ok(self.file.root());
        }
        self.file.group(group).map_err(|e| self.read_err(group, e))
    }

    /// Names of the datasets directly in `group`.
    pub fn dataset_names(&self, group: &str) -> Result<Vec<String>, DataFileError> {
        self.group(group)?.datasets().map_err(|e| self.read_err(group, e))
    }

    /// Names of the sub-groups directly in `group`.
    pub fn group_names(&self, group: &str) -> Result<Vec<String>, DataFileError> {
        self.group(group)?.groups().map_err(|e| self.read_err(group, e))
    }

    pub fn has_dataset(&self, group: &str, name: &str) -> Result<bool, DataFileError> {
        Ok(self.dataset_names(group)?.iter().any(|n| n == name))
    }

    pub fn read_err(&self, field: &str, e: impl std::fmt::Display) -> DataFileError {
        DataFileError::Read { path: self.path.clone(), field: field.into(), detail: e.to_string() }
    }

    fn dataset(&self, field: &str, hint: &'static str) -> Result<hdf5_pure::Dataset, DataFileError> {
        let (group, name) = field.rsplit_once('/').unwrap_or(("", field));
        if !self.has_dataset(group, name)? {
            return Err(DataFileError::Missing { path: self.path.clone(), field: field.into(), hint });
        }
        self.file.dataset(field).map_err(|e| self.read_err(field, e))
    }

    /// A `[rows, width]` float matrix (any numeric storage type), row-major; returns the rows.
    pub fn matrix_f32(
        &self,
        field: &str,
        width: usize,
        hint: &'static str,
    ) -> Result<(Vec<f32>, usize), DataFileError> {
        let ds = self.dataset(field, hint)?;
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        if shape.len() != 2 || shape[1] != width as u64 {
            return Err(DataFileError::Shape {
                path: self.path.clone(),
                field: field.into(),
                shape,
                expected: format!("[N, {width}]"),
            });
        }
        let values = ds.read_f32().map_err(|e| self.read_err(field, e))?;
        let rows = shape[0] as usize;
        if values.len() != rows * width {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok((values, rows))
    }

    /// A `[N]` (or `[N, 1]`) float vector.
    pub fn vector_f32(&self, field: &str, hint: &'static str) -> Result<Vec<f32>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        self.check_vector_shape(field, &shape)?;
        let values = ds.read_f32().map_err(|e| self.read_err(field, e))?;
        if values.len() as u64 != shape[0] {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok(values)
    }

    /// A `[N]` integer vector.
    pub fn vector_i64(&self, field: &str, hint: &'static str) -> Result<Vec<i64>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        self.check_vector_shape(field, &shape)?;
        ds.read_i64().map_err(|e| self.read_err(field, e))
    }

    /// A `[N]` vector of unsigned integers, read exactly: stored unsigned (any width), or
    /// signed with no negative entry. Floats are refused (a 64-bit seed does not survive them).
    pub fn vector_u64(&self, field: &str, hint: &'static str) -> Result<Vec<u64>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        self.check_vector_shape(field, &shape)?;
        let dtype = ds.dtype().map_err(|e| self.read_err(field, e))?;
        let values = match dtype {
            DType::U8 | DType::U16 | DType::U32 | DType::U64 => ds.read_u64().map_err(|e| self.read_err(field, e))?,
            DType::I8 | DType::I16 | DType::I32 | DType::I64 => {
                let v = ds.read_i64().map_err(|e| self.read_err(field, e))?;
                if let Some(bad) = v.iter().find(|&&x| x < 0) {
                    return Err(DataFileError::Layout {
                        path: self.path.clone(),
                        detail: format!("field `{field}` holds {bad}, expected unsigned integers"),
                    });
                }
                v.into_iter().map(|x| x as u64).collect()
            }
            other => {
                return Err(DataFileError::Layout {
                    path: self.path.clone(),
                    detail: format!("field `{field}` is stored as {other}, expected unsigned integers"),
                });
            }
        };
        if values.len() as u64 != shape[0] {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok(values)
    }

    /// A `[N]` string vector (fixed or variable length).
    pub fn vector_string(&self, field: &str, hint: &'static str) -> Result<Vec<String>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        ds.read_string().map_err(|e| self.read_err(field, e))
    }

    /// A `[N]` flag vector stored as bool (h5py's 1-byte enum), integers or floats: nonzero = set.
    pub fn vector_flags(&self, field: &str, hint: &'static str) -> Result<Vec<bool>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        self.check_vector_shape(field, &shape)?;
        let dtype = ds.dtype().map_err(|e| self.read_err(field, e))?;
        let flags: Vec<bool> = match dtype {
            // numpy bool: an enum over a 1-byte integer; its raw bytes are 0/1.
            DType::Enum(_) | DType::U8 | DType::I8 => {
                ds.read_raw().map_err(|e| self.read_err(field, e))?.iter().map(|&b| b != 0).collect()
            }
            _ => ds.read_f64().map_err(|e| self.read_err(field, e))?.iter().map(|&v| v != 0.0).collect(),
        };
        if flags.len() as u64 != shape[0] {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", flags.len())));
        }
        Ok(flags)
    }

    fn check_vector_shape(&self, field: &str, shape: &[u64]) -> Result<(), DataFileError> {
        let ok = shape.len() == 1 || (shape.len() == 2 && shape[1] == 1);
        if !ok {
            return Err(DataFileError::Shape {
                path: self.path.clone(),
                field: field.into(),
                shape: shape.to_vec(),
                expected: "[N]".into(),
            });
        }
        Ok(())
    }

    /// Root attributes as display strings (numbers formatted), for provenance.
    pub fn root_attrs(&self) -> Result<std::collections::HashMap<String, hdf5_pure::AttrValue>, DataFileError> {
        self.file.root().attrs().map_err(|e| self.read_err("/ (attributes)", e))
    }
}
