//! [`View`]: a message held where it lies in shared memory, read through Python's buffer
//! protocol (read-only), and given back to its publisher when the view is released (its
//! `with` block ends) and no buffer of it is still exported, or when the view is dropped.

use crate::ports::Held;
use pyo3::exceptions::PyBufferError;
use pyo3::ffi;
use pyo3::prelude::*;
use std::os::raw::c_int;

/// A held sample.
#[pyclass(unsendable)]
pub struct View {
    sample: Option<Box<dyn Held>>,
    /// Buffers of it exported and not yet released (memoryviews, numpy arrays).
    exports: usize,
    /// Released by its owner: the sample goes back once the last export is released.
    released: bool,
}

impl View {
    /// A view of `sample`.
    pub fn new(sample: Box<dyn Held>) -> Self {
        Self {
            sample: Some(sample),
            exports: 0,
            released: false,
        }
    }
}

#[pymethods]
impl View {
    /// Gives the sample back to its publisher as soon as nothing reads it (now, unless a
    /// memoryview or array of it is still alive: then when the last one goes).
    fn release(&mut self) {
        self.released = true;
        if self.exports == 0 {
            self.sample = None;
        }
    }

    /// Whether the sample is still held.
    #[getter]
    fn held(&self) -> bool {
        self.sample.is_some()
    }

    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __exit__(
        &mut self,
        _kind: Option<Bound<'_, PyAny>>,
        _value: Option<Bound<'_, PyAny>>,
        _trace: Option<Bound<'_, PyAny>>,
    ) -> bool {
        self.release();
        false
    }

    /// The buffer protocol: the sample's bytes, read-only.
    ///
    /// # Safety
    /// Called by the interpreter with a valid `view` to fill.
    unsafe fn __getbuffer__(
        mut slf: PyRefMut<'_, Self>,
        view: *mut ffi::Py_buffer,
        flags: c_int,
    ) -> PyResult<()> {
        if flags & ffi::PyBUF_WRITABLE == ffi::PyBUF_WRITABLE {
            return Err(PyBufferError::new_err(
                "a view of a sample in shared memory is read-only (take() gives a copy to change)",
            ));
        }
        if slf.released {
            return Err(PyBufferError::new_err(
                "this view was released: its sample is back with its publisher",
            ));
        }
        let Some(sample) = &slf.sample else {
            return Err(PyBufferError::new_err("this view holds no sample"));
        };
        let bytes = sample.bytes();
        let (ptr, len) = (bytes.as_ptr(), bytes.len());
        let owner = slf.as_ptr();
        // SAFETY: `view` is the interpreter's to fill; `owner` is this object, which
        // PyBuffer_FillInfo keeps a reference to while the buffer lives, so the sample
        // (dropped only when no export is left) outlives every read of `ptr`.
        let rc = unsafe {
            ffi::PyBuffer_FillInfo(
                view,
                owner,
                ptr as *mut std::os::raw::c_void,
                len as ffi::Py_ssize_t,
                1,
                flags,
            )
        };
        if rc != 0 {
            return Err(PyErr::fetch(slf.py()));
        }
        slf.exports += 1;
        Ok(())
    }

    /// A buffer of it is released: the sample goes back once the view is released and
    /// this was its last export.
    ///
    /// # Safety
    /// Called by the interpreter for a buffer `__getbuffer__` filled.
    unsafe fn __releasebuffer__(mut slf: PyRefMut<'_, Self>, _view: *mut ffi::Py_buffer) {
        slf.exports = slf.exports.saturating_sub(1);
        if slf.released && slf.exports == 0 {
            slf.sample = None;
        }
    }
}
