//! GenICam feature access with errors that name the feature and value, plus the boolean
//! queries the bindings get wrong.
use aravis::glib::translate::ToGlibPtr;
use aravis::prelude::*;
use aravis::Camera;

use crate::device::DeviceError;

/// Feature access on one camera, for messages under its name.
pub(crate) struct Features<'a> {
    pub cam: &'a Camera,
    pub name: &'a str,
}

impl Features<'_> {
    fn err(&self, feature: &str, value: impl ToString, e: aravis::glib::Error) -> DeviceError {
        DeviceError::invalid_setting(self.name, feature, value, e.message().to_string())
    }

    pub fn available(&self, feature: &str) -> bool {
        self.cam.is_feature_available(feature).unwrap_or(false)
    }

    pub fn set_string(&self, feature: &str, value: &str) -> Result<(), DeviceError> {
        self.cam
            .set_string(feature, value)
            .map_err(|e| self.err(feature, value, e))
    }

    pub fn string(&self, feature: &str) -> Result<String, DeviceError> {
        self.cam
            .string(feature)
            .map(|s| s.to_string())
            .map_err(|e| self.err(feature, "(read)", e))
    }

    pub fn set_boolean(&self, feature: &str, value: bool) -> Result<(), DeviceError> {
        self.cam
            .set_boolean(feature, value)
            .map_err(|e| self.err(feature, value, e))
    }

    pub fn boolean(&self, feature: &str) -> Result<bool, DeviceError> {
        self.cam
            .boolean(feature)
            .map_err(|e| self.err(feature, "(read)", e))
    }

    pub fn execute(&self, feature: &str) -> Result<(), DeviceError> {
        self.cam
            .execute_command(feature)
            .map_err(|e| self.err(feature, "(execute)", e))
    }

    /// The entries of an enumeration that are available now.
    pub fn entries(&self, feature: &str) -> Vec<String> {
        self.cam
            .dup_available_enumerations_as_strings(feature)
            .map(|v| v.iter().map(|s| s.to_string()).collect())
            .unwrap_or_default()
    }

    /// Sets an enumeration after checking the entry exists, so the error lists the choices.
    pub fn set_entry(&self, feature: &str, value: &str) -> Result<(), DeviceError> {
        let entries = self.entries(feature);
        if entries.is_empty() {
            return Err(DeviceError::Unsupported {
                device: self.name.to_string(),
                what: format!("the GenICam feature {feature}"),
            });
        }
        if !entries.iter().any(|e| e == value) {
            return Err(DeviceError::invalid_setting(
                self.name,
                feature,
                value,
                format!("the camera offers {}", entries.join(", ")),
            ));
        }
        self.set_string(feature, value)
    }

    /// `arv_camera_are_chunks_available` (the binding loses the boolean and panics in debug
    /// builds when it is false).
    pub fn chunks_available(&self) -> bool {
        let mut error = std::ptr::null_mut();
        // SAFETY: a live camera pointer and an out-pointer for a GError we free.
        let ok = unsafe {
            aravis_sys::arv_camera_are_chunks_available(self.cam.to_glib_none().0, &mut error)
        };
        if !error.is_null() {
            // SAFETY: we own the error Aravis set.
            unsafe { aravis::glib::ffi::g_error_free(error) };
            return false;
        }
        ok != 0
    }
}
