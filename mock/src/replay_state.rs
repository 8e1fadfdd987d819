//! What both mock cameras do alike: start and stop on the shared replay clock, wait there for
//! what is due, and go away for good on an injected disconnect.
use std::sync::Arc;
use std::time::Duration;

use evshutter_rig::device::DeviceError;

use crate::faults::FaultLog;
use crate::pacing::ReplayClock;

/// A mock device's state on the replay clock.
pub(crate) struct ReplayState {
    pub clock: Arc<ReplayClock>,
    running: bool,
    disconnected: bool,
    /// What an injected disconnect says went away ("the camera", "the device").
    what: &'static str,
}

impl ReplayState {
    pub fn new(clock: Arc<ReplayClock>, what: &'static str) -> Self {
        Self {
            clock,
            running: false,
            disconnected: false,
            what,
        }
    }

    pub fn is_running(&self) -> bool {
        self.running
    }

    /// `Acquisition::start`: starts the replay clock (once for all devices on it).
    pub fn start(&mut self, device: &str) -> Result<(), DeviceError> {
        if self.disconnected {
            return Err(self.disconnected_error(device));
        }
        self.clock.start();
        self.running = true;
        Ok(())
    }

    pub fn stop(&mut self) {
        self.running = false;
    }

    /// Fails unless the device is connected and started; `action` is what was asked (e.g.
    /// "read frames").
    pub fn check_streaming(&self, device: &str, action: &'static str) -> Result<(), DeviceError> {
        if self.disconnected {
            return Err(self.disconnected_error(device));
        }
        if !self.running {
            return Err(DeviceError::InvalidState {
                device: device.to_string(),
                action,
                state: "stopped",
            });
        }
        Ok(())
    }

    /// An injected disconnect: the device stops for good (every later call fails); counted in
    /// `log`. Returns the error to report.
    pub fn disconnect(&mut self, device: &str, log: &mut FaultLog) -> DeviceError {
        self.disconnected = true;
        self.running = false;
        log.disconnects += 1;
        self.disconnected_error(device)
    }

    /// Waits on the replay clock until `due_ns`; past `timeout`, counts one in `timeouts` and
    /// returns the timeout error.
    pub fn wait_until(
        &self,
        device: &str,
        due_ns: u64,
        timeout: Duration,
        timeouts: &mut u64,
    ) -> Result<(), DeviceError> {
        if self.clock.wait_until(due_ns, timeout) {
            Ok(())
        } else {
            *timeouts += 1;
            Err(DeviceError::timeout(device, timeout))
        }
    }

    fn disconnected_error(&self, device: &str) -> DeviceError {
        DeviceError::Disconnected {
            device: device.to_string(),
            reason: format!("{} went away (injected fault)", self.what),
        }
    }
}

/// [`Acquisition`](evshutter_rig::device::Acquisition) for a mock device that keeps its name in
/// `info.name` and its [`ReplayState`] in `state`.
macro_rules! replay_acquisition {
    ($device:ty) => {
        impl evshutter_rig::device::Acquisition for $device {
            fn start(&mut self) -> Result<(), evshutter_rig::device::DeviceError> {
                self.state.start(&self.info.name)
            }

            fn stop(&mut self) -> Result<(), evshutter_rig::device::DeviceError> {
                self.state.stop();
                Ok(())
            }

            fn is_running(&self) -> bool {
                self.state.is_running()
            }
        }
    };
}
pub(crate) use replay_acquisition;
