//! The Aravis backend against Aravis's GigE Vision simulator, over loopback, inside an isolated
//! network namespace: configuration, a few hundred streamed frames, and dropped buffers counted
//! when the simulator loses packets.
//!
//! Network safety: nothing here may ever broadcast on a real interface. The test re-runs itself
//! under `unshare -n` (root) or `unshare -rn` (user namespace), where only `lo` exists, brings
//! `lo` up, and opens the simulator by its address (a unicast). It refuses to touch Aravis in a
//! namespace that has any other interface, and is skipped (with a message) where namespaces
//! cannot be created.

use std::process::Command;
use std::time::Duration;

use aravis::prelude::*;
use aravis::GvFakeCamera;
use evshutter_rig::aravis::{interfaces, AravisCamera, AravisConfig, Region};
use evshutter_rig::device::{Acquisition, FrameCamera, FrameSettings, PixelFormat};
use evshutter_rig::pixels::CameraFormat;

const CHILD: &str = "EVSHUTTER_ARAVIS_NETNS_CHILD";
const SECOND: Duration = Duration::from_secs(2);

/// Interfaces of this process's network namespace (`/proc/self/net/dev` is per namespace,
/// unlike `/sys/class/net`).
fn interfaces_here() -> Vec<String> {
    std::fs::read_to_string("/proc/self/net/dev")
        .unwrap_or_default()
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next().map(|n| n.trim().to_string()))
        .collect()
}

/// Brings `lo` up (SIOCSIFFLAGS), as `ip link set lo up` would.
fn loopback_up() {
    // SAFETY: a datagram socket and two ioctls on a zeroed ifreq naming "lo".
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_DGRAM, 0);
        assert!(fd >= 0, "socket: {}", std::io::Error::last_os_error());
        let mut req: libc::ifreq = std::mem::zeroed();
        for (i, b) in b"lo".iter().enumerate() {
            req.ifr_name[i] = *b as libc::c_char;
        }
        assert_eq!(libc::ioctl(fd, libc::SIOCGIFFLAGS, &mut req), 0);
        req.ifr_ifru.ifru_flags |= libc::IFF_UP as libc::c_short;
        let r = libc::ioctl(fd, libc::SIOCSIFFLAGS, &mut req);
        let e = std::io::Error::last_os_error();
        libc::close(fd);
        assert_eq!(r, 0, "bringing lo up: {e}");
    }
}

/// `name`, a test of this module, as the test harness names it: its path without the crate's
/// name (`aravis_gv::name`, since the tests of this crate are one binary, tests/main.rs).
fn harness_name(name: &str) -> String {
    match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::{name}"),
        None => name.to_string(),
    }
}

/// Runs `body` in an isolated network namespace: directly if this process is the re-run child,
/// else by re-running this test under `unshare`. Returns `false` when it was skipped.
fn in_isolated_namespace(test: &str, body: impl FnOnce()) -> bool {
    let isolated = interfaces_here() == ["lo"];
    if std::env::var_os(CHILD).is_some() || isolated {
        // Already inside one (the re-run child, or a CI step wrapped in `unshare -n`).
        assert!(
            isolated,
            "refusing to run Aravis GigE code outside an isolated namespace: {:?}",
            interfaces_here()
        );
        loopback_up();
        body();
        return true;
    }
    // SAFETY: geteuid has no preconditions.
    let flags = if unsafe { libc::geteuid() } == 0 {
        "-n"
    } else {
        "-rn"
    };
    let probe = Command::new("unshare").args([flags, "true"]).status();
    if !probe.is_ok_and(|s| s.success()) {
        eprintln!("skipping {test}: cannot create a network namespace (`unshare {flags}`)");
        return false;
    }
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("unshare")
        .arg(flags)
        .arg("--")
        .arg(exe)
        .args([
            harness_name(test).as_str(),
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD, "1")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(out.status.success(), "the namespaced run failed");
    assert!(text.contains("1 passed"), "the namespaced run ran the test");
    true
}

fn open_simulated(w: u32, h: u32) -> AravisCamera {
    AravisCamera::open(&AravisConfig {
        id: Some("127.0.0.1".into()),
        format: CameraFormat::Mono8,
        store: PixelFormat::Mono8,
        region: Region {
            offset_x: 0,
            offset_y: 0,
            width: Some(w),
            height: Some(h),
        },
        buffers: 16,
        ..AravisConfig::default()
    })
    .unwrap()
}

/// The fake camera's Mono8 ramp at 10 ms exposure: `(x + y + raw block id) mod 255`.
fn ramp(id: u64, w: u32, h: u32) -> Vec<u8> {
    let raw = (id - 1) % 65_535 + 1;
    (0..h as u64)
        .flat_map(|y| (0..w as u64).map(move |x| ((x + y + raw) % 255) as u8))
        .collect()
}

#[test]
fn gige_simulator_streams_and_counts_dropped_buffers() {
    in_isolated_namespace("gige_simulator_streams_and_counts_dropped_buffers", || {
        interfaces::gige_only();
        let sim = GvFakeCamera::new(Some("127.0.0.1"), Some("EVS0001"));
        assert!(sim.is_running(), "the simulator listens on 127.0.0.1");
        let (w, h) = (320, 240);
        let mut cam = open_simulated(w, h);
        assert!(cam.camera().is_gv_device());
        assert_eq!(cam.info().serial, "EVS0001");
        assert_eq!(cam.frame_layout().to_string(), "320x240 Mono8");
        cam.configure(&FrameSettings {
            exposure_us: 10_000.0,
            frame_rate_hz: 200.0,
            pixel_format: PixelFormat::Mono8,
        })
        .unwrap();
        assert_eq!(cam.camera().exposure_time().unwrap(), 10_000.0);

        // A few hundred frames over loopback: every one arrives, pixel-exact, with ids that
        // run on past the 16-bit block-id wrap.
        cam.start().unwrap();
        let mut prev: Option<(u64, i64)> = None;
        let mut lost = 0;
        for _ in 0..300 {
            let f = cam.next_frame(SECOND).unwrap();
            assert!(
                f.pixels[..] == ramp(f.info.id, w, h)[..],
                "frame {}",
                f.info.id
            );
            if let Some((id, ns)) = prev {
                lost += f.info.lost_before;
                assert_eq!(f.info.id, id + 1 + f.info.lost_before);
                assert!(f.info.device_ns > ns);
            }
            prev = Some((f.info.id, f.info.device_ns));
        }
        cam.stop().unwrap();
        let last_id = prev.unwrap().0;
        assert!(last_id > 65_535, "ids unwrapped: {last_id}");
        let clean = cam.stream_stats();
        assert_eq!(cam.stats().frames, 300);
        assert_eq!(cam.stats().frames_lost, lost);
        assert_eq!(clean.missing_packets, 0, "{clean:?}");
        assert!(clean.received_packets > 300 * 10, "{clean:?}");
        // Nothing is lost on the wire; a loaded host can still make the simulator skip a few
        // block ids (it numbers frames by its clock), and those are counted, not hidden.
        assert!(cam.stats().frames_lost <= 30, "{:?}", cam.stats());

        // The simulator now loses 1 % of its packets: frames fail, and every failed or missing
        // frame is counted exactly once, in step with the block ids.
        sim.set_gvsp_lost_ratio(0.01);
        let lost_before_run = cam.stats().frames_lost;
        cam.start().unwrap();
        let mut frames = Vec::new();
        while frames.len() < 50 {
            let f = cam.next_frame(SECOND).unwrap();
            frames.push((f.info.id, f.info.lost_before));
        }
        cam.stop().unwrap();
        let lossy = cam.stream_stats();
        assert!(lossy.missing_packets > 0, "{lossy:?}");
        assert!(lossy.failures > 0, "{lossy:?}");
        // Every failed buffer popped was counted; a few more may still have been queued when
        // acquisition stopped (at most the 16 stream buffers).
        let seen = cam.failed_buffers();
        assert!(seen > 0 && seen <= lossy.failures, "{seen} of {lossy:?}");
        assert!(lossy.failures - seen <= 16, "{seen} of {lossy:?}");
        let lost: u64 = frames.iter().map(|f| f.1).sum();
        assert_eq!(cam.stats().frames_lost - lost_before_run, lost);
        let (first, last) = (frames[0], frames[49]);
        assert_eq!(
            last.0 - first.0 + 1,
            50 + lost - first.1,
            "delivered + lost = the block ids spanned"
        );
        assert!(
            lost >= lossy.failures,
            "{lost} lost, {} failed",
            lossy.failures
        );
        // Stream before camera before simulator (the other order waits for GVCP timeouts).
        drop(cam);
        drop(sim);
    });
}
