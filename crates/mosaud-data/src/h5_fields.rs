//! Reading typed fields out of an HDF5 file with errors that name the file and the field.
//!
//! Every field is checked against what the file stores before it is decoded
//! ([`crate::limits`]), so a corrupt shape cannot make the reader allocate more than the file
//! can hold.

use crate::file_error::DataFileError;
use crate::limits::{MAX_FIELD_BYTES, MAX_INFLATE_RATIO};
use hdf5_pure::{DType, File, Group, Layout, VlenStringReadOptions};
use std::path::{Path, PathBuf};

/// An open HDF5 file and its path, for messages.
pub(crate) struct H5File {
    pub path: PathBuf,
    pub file: File,
    /// Size of the file in bytes: the bound of everything it can store.
    pub len: u64,
}

impl H5File {
    /// Opens (reads whole into memory: kitchen files are tens of MB at most).
    pub fn open(path: &Path) -> Result<Self, DataFileError> {
        if !path.is_file() {
            return Err(DataFileError::Open { path: path.into(), detail: "no such file".into() });
        }
        let bytes =
            std::fs::read(path).map_err(|e| DataFileError::Open { path: path.into(), detail: e.to_string() })?;
        let len = bytes.len() as u64;
        let file =
            File::from_bytes(bytes).map_err(|e| DataFileError::Open { path: path.into(), detail: e.to_string() })?;
        Ok(Self { path: path.into(), file, len })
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

    pub fn has_group(&self, group: &str, name: &str) -> Result<bool, DataFileError> {
        Ok(self.group_names(group)?.iter().any(|n| n == name))
    }

    pub fn read_err(&self, field: &str, e: impl std::fmt::Display) -> DataFileError {
        DataFileError::Read { path: self.path.clone(), field: field.into(), detail: e.to_string() }
    }

    fn storage_err(&self, field: &str, detail: String) -> DataFileError {
        DataFileError::Storage { path: self.path.clone(), field: field.into(), detail }
    }

    fn dataset(&self, field: &str, hint: &'static str) -> Result<hdf5_pure::Dataset, DataFileError> {
        let (group, name) = field.rsplit_once('/').unwrap_or(("", field));
        if !self.has_dataset(group, name)? {
            return Err(DataFileError::Missing { path: self.path.clone(), field: field.into(), hint });
        }
        self.file.dataset(field).map_err(|e| self.read_err(field, e))
    }

    /// The shape of `ds`, after checking that its declared size is stored in the file
    /// ([`crate::limits`]). Returns the shape and the declared element count.
    fn checked_shape(&self, field: &str, ds: &hdf5_pure::Dataset) -> Result<(Vec<u64>, u64), DataFileError> {
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        let elem = ds.element_size().map_err(|e| self.read_err(field, e))?;
        let elements = product(&shape)
            .ok_or_else(|| self.storage_err(field, format!("declares shape {shape:?}, whose size overflows")))?;
        let declared = elements.checked_mul(elem).filter(|&b| b <= MAX_FIELD_BYTES).ok_or_else(|| {
            self.storage_err(
                field,
                format!(
                    "declares shape {shape:?} of {elem}-byte elements, more than the reader's limit of {} MiB per field",
                    MAX_FIELD_BYTES >> 20
                ),
            )
        })?;
        let short = |stored: String| {
            self.storage_err(field, format!("declares shape {shape:?} ({declared} bytes) but stores {stored}"))
        };
        match ds.layout().map_err(|e| self.read_err(field, e))? {
            Layout::Compact { size } => {
                if declared > size {
                    return Err(short(format!("{size} bytes")));
                }
            }
            Layout::Contiguous { address, size } => {
                let end = address.and_then(|a| a.checked_add(size));
                match end {
                    _ if declared == 0 => {}
                    None => return Err(short("no data".into())),
                    Some(end) if end > self.len => {
                        return Err(self.storage_err(
                            field,
                            format!(
                                "stores {size} bytes ending at byte {end}, past the end of the {}-byte file",
                                self.len
                            ),
                        ));
                    }
                    Some(_) if declared > size => return Err(short(format!("{size} bytes"))),
                    Some(_) => {}
                }
            }
            Layout::Chunked { chunk_shape, .. } => {
                if declared > 0 {
                    self.check_chunks(field, ds, &shape, &chunk_shape, elem, declared)?;
                }
            }
            Layout::Virtual => {
                return Err(self.storage_err(field, "is a virtual dataset (data mapped from other files)".into()));
            }
            other => {
                return Err(
                    self.storage_err(field, format!("has a storage layout this reader does not know ({other:?})"))
                );
            }
        }
        Ok((shape, elements))
    }

    fn check_chunks(
        &self,
        field: &str,
        ds: &hdf5_pure::Dataset,
        shape: &[u64],
        chunk_shape: &[u64],
        elem: u64,
        declared: u64,
    ) -> Result<(), DataFileError> {
        let bad = |detail: String| self.storage_err(field, detail);
        if chunk_shape.len() != shape.len() || chunk_shape.contains(&0) {
            return Err(bad(format!("has chunk shape {chunk_shape:?} for shape {shape:?}")));
        }
        let chunk_bytes = product(chunk_shape)
            .and_then(|n| n.checked_mul(elem))
            .filter(|&b| b <= MAX_FIELD_BYTES)
            .ok_or_else(|| bad(format!("declares chunks of shape {chunk_shape:?}, larger than the reader's limit")))?;
        // Chunks needed to cover the shape (each dimension rounded up).
        let needed = shape
            .iter()
            .zip(chunk_shape)
            .try_fold(1u64, |acc, (&n, &c)| acc.checked_mul(n.div_ceil(c)))
            .ok_or_else(|| bad(format!("declares shape {shape:?} in chunks {chunk_shape:?}, too many chunks")))?;
        let filters = ds.filters().len();
        let chunks = ds.chunks().map_err(|e| self.read_err(field, e))?;
        if (chunks.len() as u64) < needed {
            return Err(bad(format!(
                "declares shape {shape:?} ({declared} bytes) in {needed} chunks but stores {}",
                chunks.len()
            )));
        }
        for c in &chunks {
            let end = c.address.checked_add(c.storage_size).filter(|&e| e <= self.len);
            if end.is_none() {
                return Err(bad(format!(
                    "has a chunk of {} bytes at byte {}, past the end of the {}-byte file",
                    c.storage_size, c.address, self.len
                )));
            }
            // A chunk whose mask skips every filter is stored raw.
            let all_skipped = c.filter_mask != 0 && c.filter_mask.count_ones() as usize >= filters;
            let ratio = if filters > 0 && !all_skipped { MAX_INFLATE_RATIO } else { 1 };
            if chunk_bytes > c.storage_size.saturating_mul(ratio) {
                return Err(bad(format!(
                    "has a chunk stored in {} bytes that would decode to {chunk_bytes} bytes",
                    c.storage_size
                )));
            }
        }
        Ok(())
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
        let (shape, elements) = self.checked_shape(field, &ds)?;
        let values = ds.read_f32().map_err(|e| self.read_err(field, e))?;
        if values.len() as u64 != elements {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok((values, shape[0] as usize))
    }

    /// A `[N]` (or `[N, 1]`) float vector.
    pub fn vector_f32(&self, field: &str, hint: &'static str) -> Result<Vec<f32>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let (shape, elements) = self.vector_shape(field, &ds)?;
        let values = ds.read_f32().map_err(|e| self.read_err(field, e))?;
        if values.len() as u64 != elements {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok(values)
    }

    /// A `[N]` integer vector (integers of any width; floats are refused).
    pub fn vector_i64(&self, field: &str, hint: &'static str) -> Result<Vec<i64>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let (shape, elements) = self.vector_shape(field, &ds)?;
        let dtype = ds.dtype().map_err(|e| self.read_err(field, e))?;
        if !is_integer(&dtype) {
            return Err(DataFileError::Layout {
                path: self.path.clone(),
                detail: format!("field `{field}` is stored as {dtype}, expected integers"),
            });
        }
        let values = ds.read_i64().map_err(|e| self.read_err(field, e))?;
        if values.len() as u64 != elements {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok(values)
    }

    /// A `[N]` vector of unsigned integers, read exactly: stored unsigned (any width), or
    /// signed with no negative entry. Floats are refused (a 64-bit seed does not survive them).
    pub fn vector_u64(&self, field: &str, hint: &'static str) -> Result<Vec<u64>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let (shape, elements) = self.vector_shape(field, &ds)?;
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
        if values.len() as u64 != elements {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok(values)
    }

    /// A `[N]` string vector (fixed or variable length).
    pub fn vector_string(&self, field: &str, hint: &'static str) -> Result<Vec<String>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let (shape, elements) = self.vector_shape(field, &ds)?;
        let dtype = ds.dtype().map_err(|e| self.read_err(field, e))?;
        let values = match dtype {
            DType::VariableLengthString => {
                let limits = VlenStringReadOptions::new()
                    .with_max_elements(usize::try_from(elements).unwrap_or(usize::MAX))
                    .with_max_payload_bytes(usize::try_from(self.len).unwrap_or(usize::MAX));
                ds.read_vlen_strings(limits).map_err(|e| self.read_err(field, e))?
            }
            DType::String => ds.read_string().map_err(|e| self.read_err(field, e))?,
            other => {
                return Err(DataFileError::Layout {
                    path: self.path.clone(),
                    detail: format!("field `{field}` is stored as {other}, expected strings"),
                });
            }
        };
        if values.len() as u64 != elements {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", values.len())));
        }
        Ok(values)
    }

    /// A `[N]` flag vector stored as bool (h5py's 1-byte enum), integers or floats: nonzero = set.
    pub fn vector_flags(&self, field: &str, hint: &'static str) -> Result<Vec<bool>, DataFileError> {
        let ds = self.dataset(field, hint)?;
        let (shape, elements) = self.vector_shape(field, &ds)?;
        let dtype = ds.dtype().map_err(|e| self.read_err(field, e))?;
        let elem = ds.element_size().map_err(|e| self.read_err(field, e))?;
        let flags: Vec<bool> = match dtype {
            // numpy bool: an enum over a 1-byte integer; its raw bytes are 0/1.
            DType::Enum(_) | DType::U8 | DType::I8 if elem == 1 => {
                ds.read_raw().map_err(|e| self.read_err(field, e))?.iter().map(|&b| b != 0).collect()
            }
            DType::Enum(_) => {
                return Err(DataFileError::Layout {
                    path: self.path.clone(),
                    detail: format!(
                        "field `{field}` is an enum of {elem}-byte integers, expected numpy bools (1 byte)"
                    ),
                });
            }
            d if is_integer(&d) || matches!(d, DType::F32 | DType::F64) => {
                ds.read_f64().map_err(|e| self.read_err(field, e))?.iter().map(|&v| v != 0.0).collect()
            }
            other => {
                return Err(DataFileError::Layout {
                    path: self.path.clone(),
                    detail: format!("field `{field}` is stored as {other}, expected flags (bool, integers or floats)"),
                });
            }
        };
        if flags.len() as u64 != elements {
            return Err(self.read_err(field, format!("{} values stored for shape {shape:?}", flags.len())));
        }
        Ok(flags)
    }

    /// The shape of a `[N]` (or `[N, 1]`) field, checked against its storage.
    fn vector_shape(&self, field: &str, ds: &hdf5_pure::Dataset) -> Result<(Vec<u64>, u64), DataFileError> {
        let shape = ds.shape().map_err(|e| self.read_err(field, e))?;
        let ok = shape.len() == 1 || (shape.len() == 2 && shape[1] == 1);
        if !ok {
            return Err(DataFileError::Shape {
                path: self.path.clone(),
                field: field.into(),
                shape: shape.to_vec(),
                expected: "[N]".into(),
            });
        }
        self.checked_shape(field, ds)
    }

    /// Root attributes, for provenance.
    pub fn root_attrs(&self) -> Result<std::collections::HashMap<String, hdf5_pure::AttrValue>, DataFileError> {
        self.file.root().attrs().map_err(|e| self.read_err("/ (attributes)", e))
    }
}

fn product(dims: &[u64]) -> Option<u64> {
    dims.iter().try_fold(1u64, |acc, &d| acc.checked_mul(d))
}

fn is_integer(d: &DType) -> bool {
    matches!(d, DType::I8 | DType::I16 | DType::I32 | DType::I64 | DType::U8 | DType::U16 | DType::U32 | DType::U64)
}
