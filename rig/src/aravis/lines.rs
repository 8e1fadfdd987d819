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

/// One GenICam feature write of a trigger set-up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum FeatureWrite {
    Entry(&'static str, String),
    Boolean(&'static str, bool),
}

/// The feature writes for `trigger`, in the order Spinnaker documents for the Blackfly S
/// (FLIR's `Trigger` example and "Configuring Synchronized Capture"): `TriggerMode = Off`
/// first (the source cannot change while triggering is on), then `TriggerSelector =
/// FrameStart`, the source and activation, `TriggerOverlap = ReadOut` (a trigger may arrive
/// during readout, else triggers during readout are ignored), `AcquisitionFrameRateEnable =
/// false` (else the frame-rate limit throttles the triggers), and `TriggerMode = On` last.
/// Free run switches triggering off and the frame-rate control back on. `has` says which
/// features (or `Feature=Entry` pairs) the camera offers; absent optional ones are skipped.
pub(crate) fn trigger_plan(
    trigger: &FrameTrigger,
    has: &dyn Fn(&str) -> bool,
) -> Vec<FeatureWrite> {
    use FeatureWrite::{Boolean, Entry};
    let mut plan = vec![Entry("TriggerMode", "Off".into())];
    if has("TriggerSelector=FrameStart") {
        plan.push(Entry("TriggerSelector", "FrameStart".into()));
    }
    let (source, activation) = match trigger {
        FrameTrigger::FreeRun => {
            if has("AcquisitionFrameRateEnable") {
                plan.push(Boolean("AcquisitionFrameRateEnable", true));
            }
            return plan;
        }
        FrameTrigger::Software => ("Software".to_string(), None),
        FrameTrigger::Line { line, activation } => (line.clone(), Some(activation.clone())),
    };
    plan.push(Entry("TriggerSource", source));
    if let Some(a) = activation {
        if has("TriggerActivation") {
            plan.push(Entry("TriggerActivation", a));
        }
    }
    if has("TriggerOverlap=ReadOut") {
        plan.push(Entry("TriggerOverlap", "ReadOut".into()));
    }
    if has("AcquisitionFrameRateEnable") {
        plan.push(Boolean("AcquisitionFrameRateEnable", false));
    }
    plan.push(Entry("TriggerMode", "On".into()));
    plan
}

impl FrameTriggerInput for AravisCamera {
    fn set_frame_trigger(&mut self, trigger: &FrameTrigger) -> Result<(), DeviceError> {
        let f = self.features();
        if let FrameTrigger::Line { activation, .. } = trigger {
            if !f.available("TriggerActivation") && activation != "RisingEdge" {
                return Err(DeviceError::Unsupported {
                    device: self.info_name(),
                    what: format!("TriggerActivation {activation}"),
                });
            }
        }
        let has = |what: &str| match what.split_once('=') {
            Some((feature, entry)) => f.entries(feature).iter().any(|e| e == entry),
            None => f.available(what),
        };
        for write in trigger_plan(trigger, &has) {
            match write {
                FeatureWrite::Entry(feature, value) => f.set_entry(feature, &value)?,
                FeatureWrite::Boolean(feature, value) => f.set_boolean(feature, value)?,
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
