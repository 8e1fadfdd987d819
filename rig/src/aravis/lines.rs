//! Digital I/O through GenICam features: the strobe output (`LineSelector`, `LineMode`,
//! `LineInverter`, `LineSource`) and frame-start triggering (`TriggerSelector = FrameStart`,
//! `TriggerMode`, `TriggerSource`, `TriggerActivation`).
use super::camera::AravisCamera;
use crate::device::{
    DeviceError, FrameTrigger, FrameTriggerInput, StrobeOutput, StrobeSettings, StrobeSource,
};

impl StrobeOutput for AravisCamera {
    fn lines(&self) -> Vec<String> {
        self.features().entries("LineSelector")
    }

    /// Selects the line, makes it an output driven by ExposureActive, sets its inverter, and
    /// on a Blackfly S Line2 switches the 3.3 V supply off (`V3_3Enable`), which turns the pin
    /// into the fast non-isolated GPIO. `None` returns the strobe line to an input.
    fn set_strobe(&mut self, settings: Option<&StrobeSettings>) -> Result<(), DeviceError> {
        let f = self.features();
        let Some(s) = settings else {
            if let Some(old) = self.strobe_state() {
                f.set_entry("LineSelector", &old.line)?;
                if f.entries("LineSource").iter().any(|e| e == "Off") {
                    f.set_string("LineSource", "Off")?;
                }
                f.set_entry("LineMode", "Input")?;
            }
            self.set_strobe_state(None);
            return Ok(());
        };
        let source = match s.source {
            StrobeSource::ExposureActive => "ExposureActive",
            StrobeSource::ExposureStartPulse { .. } => {
                return Err(DeviceError::Unsupported {
                    device: self.info_name(),
                    what: "a fixed-width strobe pulse (route a counter to the line instead)".into(),
                })
            }
        };
        f.set_entry("LineSelector", &s.line)?;
        if f.available("V3_3Enable") {
            f.set_boolean("V3_3Enable", false)?;
        }
        f.set_entry("LineMode", "Output")?;
        if f.available("LineInverter") {
            f.set_boolean("LineInverter", s.inverted)?;
        } else if s.inverted {
            return Err(DeviceError::Unsupported {
                device: self.info_name(),
                what: "LineInverter".into(),
            });
        }
        f.set_entry("LineSource", source)?;
        self.set_strobe_state(Some(s.clone()));
        Ok(())
    }

    fn strobe(&self) -> Option<StrobeSettings> {
        self.strobe_state()
    }
}

impl AravisCamera {
    fn info_name(&self) -> String {
        crate::device::FrameCamera::info(self).name.clone()
    }

    /// Reads the strobe configuration of `line` back from the camera: (LineMode, LineSource,
    /// LineInverter).
    pub fn read_line(&self, line: &str) -> Result<(String, String, bool), DeviceError> {
        let f = self.features();
        f.set_entry("LineSelector", line)?;
        let inverter = if f.available("LineInverter") {
            f.boolean("LineInverter")?
        } else {
            false
        };
        Ok((f.string("LineMode")?, f.string("LineSource")?, inverter))
    }
}

impl FrameTriggerInput for AravisCamera {
    fn set_frame_trigger(&mut self, trigger: &FrameTrigger) -> Result<(), DeviceError> {
        let f = self.features();
        if f.entries("TriggerSelector")
            .iter()
            .any(|e| e == "FrameStart")
        {
            f.set_string("TriggerSelector", "FrameStart")?;
        }
        match trigger {
            FrameTrigger::FreeRun => {
                f.set_entry("TriggerMode", "Off")?;
                if f.available("AcquisitionFrameRateEnable") {
                    f.set_boolean("AcquisitionFrameRateEnable", true)?;
                }
            }
            FrameTrigger::Software => {
                f.set_entry("TriggerSource", "Software")?;
                f.set_entry("TriggerMode", "On")?;
            }
            FrameTrigger::Line { line, activation } => {
                f.set_entry("TriggerSource", line)?;
                if f.available("TriggerActivation") {
                    f.set_entry("TriggerActivation", activation)?;
                } else if activation != "RisingEdge" {
                    return Err(DeviceError::Unsupported {
                        device: self.info_name(),
                        what: format!("TriggerActivation {activation}"),
                    });
                }
                f.set_entry("TriggerMode", "On")?;
            }
        }
        self.set_trigger_state(trigger.clone());
        Ok(())
    }

    fn frame_trigger(&self) -> FrameTrigger {
        self.trigger_state()
    }

    fn software_trigger(&mut self) -> Result<(), DeviceError> {
        self.features().execute("TriggerSoftware")
    }
}
