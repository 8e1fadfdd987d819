//! `--method auto`: the most accurate model-free method that keeps up with the camera.
//!
//! Order of preference, from the correction benchmark (README *Correction benchmark*: mean
//! PSNR over the simulated scenes, sharp RS): `linear` (41.3 dB), `warp` (40.2 dB),
//! `integrate` (34.4 dB). A method keeps up when its measured correction time (a moving
//! average over its last frames) fits in 80 % of the frame interval times the number of
//! workers. A method not measured yet is tried on one frame; one found too slow is tried again
//! every 10 s (the scene may have become simpler). `integrate` is the floor: it is chosen when
//! nothing better fits, or before the frame rate is known.
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use crate::correct::Method;

pub const ORDER: [Method; 3] = [Method::Linear, Method::Warp, Method::Integrate];
const FLOOR: Method = Method::Integrate;
const REPROBE: Duration = Duration::from_secs(10);
const HEADROOM: f64 = 0.8;

#[derive(Default)]
pub struct Auto {
    /// Moving average of each method's correction time, ms.
    est_ms: BTreeMap<&'static str, f64>,
    probed: BTreeMap<&'static str, Instant>,
}

impl Auto {
    /// The method for the next frame and why; `budget_ms`: frame interval × workers.
    pub fn choose(&mut self, budget_ms: Option<f64>) -> (Method, String) {
        let Some(budget) = budget_ms.filter(|b| b.is_finite() && *b > 0.0) else {
            return (FLOOR, "frame rate not known yet".into());
        };
        let limit = budget * HEADROOM;
        for m in ORDER {
            if m == FLOOR {
                break;
            }
            match self.est_ms.get(m.name()) {
                None if !self.probed.contains_key(m.name()) => {
                    self.probed.insert(m.name(), Instant::now());
                    return (m, format!("trying {m} (not measured yet)"));
                }
                None => {}
                Some(&ms) if ms <= limit => {
                    return (m, format!("{m} {ms:.0} ms fits {limit:.0} ms"));
                }
                Some(_) => {
                    let due = self
                        .probed
                        .get(m.name())
                        .is_none_or(|t| t.elapsed() > REPROBE);
                    if due {
                        self.probed.insert(m.name(), Instant::now());
                        return (m, format!("trying {m} again"));
                    }
                }
            }
        }
        let slower: Vec<String> = ORDER
            .iter()
            .filter(|m| **m != FLOOR)
            .filter_map(|m| {
                self.est_ms
                    .get(m.name())
                    .map(|ms| format!("{m} {ms:.0} ms"))
            })
            .collect();
        (
            FLOOR,
            format!(
                "integrate: {} over {limit:.0} ms",
                if slower.is_empty() {
                    "others".to_string()
                } else {
                    slower.join(", ")
                }
            ),
        )
    }

    /// A frame took `ms` with `method`.
    pub fn measured(&mut self, method: Method, ms: f64) {
        let e = self.est_ms.entry(method.name()).or_insert(ms);
        *e = 0.7 * *e + 0.3 * ms;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falls_back_to_integrate_when_slow() {
        let mut a = Auto::default();
        assert_eq!(a.choose(None).0, Method::Integrate);
        assert_eq!(a.choose(Some(33.0)).0, Method::Linear); // probe
        a.measured(Method::Linear, 150.0);
        assert_eq!(a.choose(Some(33.0)).0, Method::Warp); // probe
        a.measured(Method::Warp, 170.0);
        let (m, why) = a.choose(Some(33.0));
        assert_eq!(m, Method::Integrate);
        assert!(why.contains("linear 150 ms"), "{why}");
        // A slow camera leaves time for the best method.
        assert_eq!(a.choose(Some(500.0)).0, Method::Linear);
    }
}
