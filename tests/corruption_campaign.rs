//! A repeatable corruption campaign (issue 17, item 9): corruptions of a simulated sequence, its
//! event file, its manifest and tables, rig files, and recordings killed with SIGKILL at random
//! moments, each run through the release-facing commands under a time limit and an address-
//! space limit (`setrlimit(RLIMIT_AS)`, what `ulimit -v` sets). Every run must end in a clear
//! error (non-zero exit, an `error:` message naming what is wrong) or a correct result (checked
//! against the untouched data), with no panic, no hang, and no input file changed.
//!
//! The seed is fixed, so a failure reproduces; `EVSHUTTER_CAMPAIGN_SEED` picks another. The
//! totals are printed (`cargo test --test main corruption_campaign -- --nocapture`) and quoted in
//! README's reliability section. Huge timestamps are left out: their encoder fix is issue 17
//! item 1, handled apart.
use std::collections::BTreeMap;
use std::hash::{Hash, Hasher};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use evshutter::rig::events::EventBuffer;
use evshutter::rig::sequence::SequenceReader;

use crate::common::{self, Rng};

/// Per-run limits.
const TIME_LIMIT: Duration = Duration::from_secs(30);
const MEMORY_LIMIT_BYTES: u64 = 4 << 30;

#[derive(Default, Debug)]
struct Totals {
    runs: u64,
    clear_errors: u64,
    correct_results: u64,
    panics: u64,
    hangs: u64,
    silently_wrong: u64,
    unclear_errors: u64,
    inputs_changed: u64,
    failures: Vec<String>,
    /// Per case name: (runs, clear errors, correct results).
    by_case: BTreeMap<String, (u64, u64, u64)>,
}

/// What a run must give.
enum Expect {
    /// A non-zero exit whose message contains this text.
    Error(&'static str),
    /// Exit 0 and output for which the check returns true, or a clear error.
    OkIf(Box<dyn Fn(&str) -> bool>),
    /// Any clear error or a success: for damage that may be harmless (a deleted optional key).
    Either,
}

struct Outcome {
    code: Option<i32>,
    signal: Option<i32>,
    timed_out: bool,
    out: String,
}

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_evshutter")
}

/// Runs `evshutter args` under the limits.
fn limited(args: &[String]) -> Outcome {
    let mut cmd = Command::new(bin());
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    unsafe {
        cmd.pre_exec(|| common::set_rlimit(libc::RLIMIT_AS, MEMORY_LIMIT_BYTES));
    }
    let mut child = cmd.spawn().expect("starting evshutter");
    // Drain the pipes on threads so a chatty child cannot block on a full pipe.
    let mut so = child.stdout.take().unwrap();
    let mut se = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut so, &mut s).ok();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut se, &mut s).ok();
        s
    });
    let started = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if started.elapsed() > TIME_LIMIT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    use std::os::unix::process::ExitStatusExt;
    Outcome {
        code: status.code(),
        signal: status.signal(),
        timed_out,
        out: format!(
            "{}{}",
            t_out.join().unwrap_or_default(),
            t_err.join().unwrap_or_default()
        ),
    }
}

/// A hash of every file under `p` (names and contents).
fn tree_hash(p: &Path) -> u64 {
    fn walk(p: &Path, h: &mut std::collections::hash_map::DefaultHasher) {
        if p.is_dir() {
            let mut entries: Vec<PathBuf> = std::fs::read_dir(p)
                .map(|r| r.flatten().map(|e| e.path()).collect())
                .unwrap_or_default();
            entries.sort();
            for e in entries {
                e.file_name().hash(h);
                walk(&e, h);
            }
        } else if let Ok(b) = std::fs::read(p) {
            b.hash(h);
        }
    }
    let mut h = std::collections::hash_map::DefaultHasher::new();
    walk(p, &mut h);
    h.finish()
}

impl Totals {
    /// Runs one case: `inputs` must be unchanged afterwards.
    fn case(&mut self, name: &str, args: &[String], inputs: &[&Path], expect: Expect) {
        let before: Vec<u64> = inputs.iter().map(|p| tree_hash(p)).collect();
        let o = limited(args);
        let after: Vec<u64> = inputs.iter().map(|p| tree_hash(p)).collect();
        self.runs += 1;
        let (e0, c0) = (self.clear_errors, self.correct_results);
        self.judge(name, args, &o, before != after, expect);
        let row = self.by_case.entry(name.to_string()).or_default();
        row.0 += 1;
        row.1 += self.clear_errors - e0;
        row.2 += self.correct_results - c0;
    }

    fn judge(&mut self, name: &str, args: &[String], o: &Outcome, changed: bool, expect: Expect) {
        let fail = |what: &str, t: &mut Totals| {
            t.failures.push(format!(
                "{name}: {what} (exit {:?}, signal {:?}): evshutter {}\n{}",
                o.code,
                o.signal,
                args.join(" "),
                o.out.chars().take(1500).collect::<String>()
            ))
        };
        if changed {
            self.inputs_changed += 1;
            fail("an input changed", self);
        }
        if o.timed_out {
            self.hangs += 1;
            return fail("hung past the time limit", self);
        }
        if o.out.contains("panicked") || o.code == Some(101) || o.signal.is_some() {
            self.panics += 1;
            return fail("panicked, aborted or was killed (memory limit?)", self);
        }
        let ok = o.code == Some(0);
        let error_line = o.out.lines().find(|l| l.starts_with("error:"));
        let clear = !ok && error_line.is_some_and(|l| l.len() > 12);
        match expect {
            Expect::Error(needle) => {
                if ok {
                    self.silently_wrong += 1;
                    fail(
                        &format!("exit 0 where an error naming {needle:?} was due"),
                        self,
                    );
                } else if clear && o.out.contains(needle) {
                    self.clear_errors += 1;
                } else {
                    self.unclear_errors += 1;
                    fail(&format!("error without {needle:?}"), self);
                }
            }
            Expect::OkIf(check) => {
                if ok && check(&o.out) {
                    self.correct_results += 1;
                } else if ok {
                    self.silently_wrong += 1;
                    fail("exit 0 with a wrong result", self);
                } else if clear {
                    self.clear_errors += 1;
                } else {
                    self.unclear_errors += 1;
                    fail("unclear error", self);
                }
            }
            Expect::Either => {
                if ok {
                    self.correct_results += 1;
                } else if clear {
                    self.clear_errors += 1;
                } else {
                    self.unclear_errors += 1;
                    fail("unclear error", self);
                }
            }
        }
    }
}

fn strs(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn p(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

/// The tests' mock rig, its event camera with biases (a key to break).
fn rig_with_biases() -> String {
    common::MOCK_RIG.trim_start().replace(
        "device = \"mock\"\n",
        "device = \"mock\"\nbiases = { diff_on = 10, diff_off = -5 }\n",
    )
}

#[test]
fn corruption_campaign() {
    let seed = std::env::var("EVSHUTTER_CAMPAIGN_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5EED_2026_u64);
    let mut rng = Rng(seed | 1);
    let started = Instant::now();
    let work = tempfile::tempdir().unwrap();
    let seq = work.path().join("seq");
    let mut sim_args = common::calib_board_args("2", "160", seq.to_str().unwrap());
    sim_args.push("--no-fsync");
    let sim = limited(&strs(&sim_args));
    assert_eq!(sim.code, Some(0), "simulate failed:\n{}", sim.out);
    let pristine = SequenceReader::open(&seq).unwrap();
    let events = pristine.event_count().unwrap();
    let events_line = format!("decoded {events} CD events");
    drop(pristine);
    let mut t = Totals::default();

    // The untouched sequence: every command gives the right answer.
    let el = events_line.clone();
    t.case(
        "pristine info --verify",
        &strs(&["info", seq.to_str().unwrap(), "--verify"]),
        &[&seq],
        Expect::OkIf(Box::new(move |o| {
            o.contains("verified    ok") && o.contains(&el)
        })),
    );

    let raw_len = std::fs::metadata(seq.join("events.raw")).unwrap().len();
    let mut n = 0;
    let mut damaged = |name: &str, damage: &mut dyn FnMut(&Path)| -> PathBuf {
        n += 1;
        let d = work.path().join(format!("{n:03}-{name}"));
        common::copy_dir(&seq, &d);
        damage(&d);
        d
    };

    // 1. events.raw truncated at random points: the complete manifest's size gives it away.
    for k in 0..24 {
        let at = 200 + rng.below(raw_len - 400);
        let d = damaged("truncated", &mut |d| {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(d.join("events.raw"))
                .unwrap();
            f.set_len(at).unwrap();
        });
        t.case(
            "truncated events.raw: info --verify",
            &strs(&["info", &p(&d), "--verify"]),
            &[&d],
            Expect::Error("events.raw"),
        );
        let out = work.path().join(format!("out-trunc-{k}"));
        t.case(
            "truncated events.raw: correct",
            &strs(&["correct", &p(&d), "-o", &p(&out)]),
            &[&d],
            Expect::Error("--salvage"),
        );
        if k < 3 {
            t.case(
                "truncated events.raw: replay",
                &strs(&["replay", &p(&d), "--speed", "0"]),
                &[&d],
                Expect::Error("events.raw"),
            );
        }
    }

    // 2. Bit flips in the stream (1, 8 or 200 of them).
    for k in 0..30 {
        let flips = [1u64, 8, 200][k % 3];
        let mut at: Vec<(u64, u8)> = (0..flips)
            .map(|_| (120 + rng.below(raw_len - 120), 1u8 << rng.below(8)))
            .collect();
        let d = damaged("flipped", &mut |d| {
            let path = d.join("events.raw");
            let mut b = std::fs::read(&path).unwrap();
            for &(i, bit) in &at {
                b[i as usize] ^= bit;
            }
            std::fs::write(&path, b).unwrap();
        });
        at.clear();
        t.case(
            "flipped events.raw: info --verify",
            &strs(&["info", &p(&d), "--verify"]),
            &[&d],
            Expect::Error("CRC-32"),
        );
        let out = work.path().join(format!("out-flip-{k}"));
        t.case(
            "flipped events.raw: correct",
            &strs(&["correct", &p(&d), "-o", &p(&out)]),
            &[&d],
            Expect::Error("CRC-32"),
        );
        if k < 3 {
            t.case(
                "flipped events.raw: replay",
                &strs(&["replay", &p(&d), "--speed", "0"]),
                &[&d],
                Expect::Error("CRC-32"),
            );
        }
    }

    // 3. The seek index and the checksum file damaged.
    for k in 0..12 {
        let d = damaged("index", &mut |d| {
            let (file, keep) = if k % 2 == 0 {
                ("events.idx", 16)
            } else {
                ("events.sums", 20)
            };
            let path = d.join(file);
            let mut b = std::fs::read(&path).unwrap();
            let i = keep + rng.below((b.len() - keep) as u64) as usize;
            b[i] ^= 0x24;
            std::fs::write(&path, b).unwrap();
        });
        t.case(
            "damaged events.idx / events.sums: info --verify",
            &strs(&["info", &p(&d), "--verify"]),
            &[&d],
            Expect::Error(if k % 2 == 0 {
                "events.idx"
            } else {
                "events.sums"
            }),
        );
    }

    // 4. Wrong formats and unreadable event files.
    let raw = seq.join("events.raw");
    for f in ["evt2", "evt21"] {
        t.case(
            "wrong --format",
            &strs(&["inspect", &p(&raw), "--format", f]),
            &[&seq],
            Expect::Error("the header names evt3"),
        );
    }
    let junk = work.path().join("junk");
    std::fs::create_dir_all(&junk).unwrap();
    let random: Vec<u8> = (0..50_000).map(|_| rng.next() as u8).collect();
    std::fs::write(junk.join("random.raw"), &random).unwrap();
    std::fs::write(junk.join("empty.raw"), b"").unwrap();
    std::fs::write(
        junk.join("header-only.raw"),
        b"% evt 3.0\n% geometry 640x480\n",
    )
    .unwrap();
    let header = std::fs::read(&raw).unwrap();
    std::fs::write(junk.join("cut-header.raw"), &header[..40]).unwrap();
    for (name, needle) in [
        ("random.raw", "random.raw"),
        ("empty.raw", "empty"),
        ("header-only.raw", ""),
        ("cut-header.raw", ""),
    ] {
        let f = junk.join(name);
        let expect = if needle.is_empty() {
            Expect::Either
        } else {
            Expect::Error(needle)
        };
        t.case("event file", &strs(&["inspect", &p(&f)]), &[&junk], expect);
        let out = work.path().join(format!("conv-{name}.dat"));
        t.case(
            "event file convert",
            &strs(&["convert", &p(&f), &p(&out)]),
            &[&junk],
            Expect::Either,
        );
    }

    // 5. Broken manifests: a line deleted, a value replaced, the file cut or garbled.
    let manifest = std::fs::read_to_string(seq.join("sequence.toml")).unwrap();
    let lines: Vec<&str> = manifest.lines().collect();
    for k in 0..40 {
        let text = match k % 4 {
            0 => {
                let i = rng.below(lines.len() as u64) as usize;
                lines
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(_, l)| *l)
                    .collect::<Vec<_>>()
                    .join("\n")
            }
            1 => {
                let with_value: Vec<&&str> = lines.iter().filter(|l| l.contains(" = ")).collect();
                let l = with_value[rng.below(with_value.len() as u64) as usize];
                let key = l.split(" = ").next().unwrap();
                let bad = ["999999999", "-1", "\"x\"", "1e400", "[]"][rng.below(5) as usize];
                manifest.replacen(l, &format!("{key} = {bad}"), 1)
            }
            2 => manifest[..rng.below(manifest.len() as u64) as usize].to_string(),
            _ => {
                let mut b = manifest.clone().into_bytes();
                for _ in 0..5 {
                    let i = rng.below(b.len() as u64) as usize;
                    b[i] = b"#=[]\"\n\x00z9"[rng.below(9) as usize];
                }
                String::from_utf8_lossy(&b).into_owned()
            }
        };
        let d = damaged("manifest", &mut |d| {
            std::fs::write(d.join("sequence.toml"), &text).unwrap();
        });
        // Harmless edits (a deleted `finished` line) may verify; then the decoded data must be
        // the untouched sequence's.
        let el = events_line.clone();
        t.case(
            "broken manifest: info --verify",
            &strs(&["info", &p(&d), "--verify"]),
            &[&d],
            Expect::OkIf(Box::new(move |o| o.contains(&el))),
        );
    }

    // 6. Broken tables and frames.
    for k in 0..12 {
        let d = damaged("frames", &mut |d| match k % 4 {
            0 => std::fs::remove_file(d.join("frames/000001.png")).unwrap(),
            1 => std::fs::write(d.join("frames/000000.png"), b"").unwrap(),
            2 => {
                let f = d.join("frames/000001.png");
                let len = std::fs::metadata(&f).unwrap().len() as usize;
                std::fs::write(&f, vec![0xA5; len]).unwrap();
            }
            _ => {
                let f = d.join("frames.csv");
                let t = std::fs::read_to_string(&f).unwrap();
                std::fs::write(&f, &t[..t.len() - 1 - rng.below(20) as usize]).unwrap();
            }
        });
        let out = work.path().join(format!("out-frames-{k}"));
        t.case(
            "broken frame: correct",
            &strs(&["correct", &p(&d), "-o", &p(&out)]),
            &[&d],
            Expect::Error("frame"),
        );
    }

    // 7. Broken rig files.
    let rig = rig_with_biases();
    for k in 0..24 {
        let text = match k % 4 {
            0 => rig.replace(
                "diff_on = 10",
                ["turbo = 5", "diff_on = \"high\"", "diff_on = 99999999999"][k / 4 % 3],
            ),
            1 => rig[..rng.below(rig.len() as u64) as usize].to_string(),
            2 => {
                let l: Vec<&str> = rig.lines().filter(|l| l.contains(" = ")).collect();
                let line = l[rng.below(l.len() as u64) as usize];
                rig.replace(line, &format!("{} = -7", line.split(" = ").next().unwrap()))
            }
            _ => String::from_utf8_lossy(&(0..400).map(|_| rng.next() as u8).collect::<Vec<_>>())
                .into_owned(),
        };
        let f = junk.join(format!("rig-{k}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = work.path().join(format!("cap-{k}"));
        t.case(
            "broken rig file: capture",
            &strs(&[
                "capture",
                "--rig",
                &p(&f),
                "--mock",
                &p(&seq),
                "--fast",
                "-o",
                &p(&out),
            ]),
            &[&f, &seq],
            Expect::Either,
        );
    }

    // 8. Recordings killed with SIGKILL at random moments: they read back exactly up to their
    // last checkpoint, and `info --verify` reports what lies after it.
    let source = SequenceReader::open(&seq).unwrap();
    for k in 0..8 {
        let out = work.path().join(format!("rec-{k}"));
        let mut child = Command::new(bin())
            .args([
                "record",
                "--mock",
                &p(&seq),
                "--speed",
                "0.05",
                "--no-fsync",
                "-o",
                &p(&out),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(400 + rng.below(2000)));
        let _ = child.kill();
        let _ = child.wait();
        if !out.join("events.raw").exists() {
            continue;
        }
        t.case(
            "killed recording: info --verify",
            &strs(&["info", &p(&out), "--verify"]),
            &[&out],
            Expect::OkIf(Box::new(|o| {
                o.contains("verified    ok") || o.contains("status      complete")
            })),
        );
        // Up to the last checkpoint the events are the source's, exactly.
        if let Ok(r) = SequenceReader::open(&out) {
            if let Some(until) = r.recovery().durable_until_us {
                let (mut a, mut b) = (EventBuffer::new(), EventBuffer::new());
                r.read_window(0, until, &mut a, &mut Vec::new()).unwrap();
                source
                    .read_window(0, until, &mut b, &mut Vec::new())
                    .unwrap();
                t.runs += 1;
                if a.as_slice().t == b.as_slice().t && a.as_slice().x == b.as_slice().x {
                    t.correct_results += 1;
                } else {
                    t.silently_wrong += 1;
                    t.failures
                        .push(format!("rec-{k}: events before the checkpoint differ"));
                }
            }
        }
    }

    let peak_kib = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut u);
        u.ru_maxrss
    };
    for (name, (runs, errors, correct)) in &t.by_case {
        println!("  {name}: {runs} runs, {errors} clear errors, {correct} correct results");
    }
    let mut summary = BTreeMap::new();
    summary.insert("runs", t.runs);
    summary.insert("clear errors", t.clear_errors);
    summary.insert("correct results", t.correct_results);
    summary.insert("panics", t.panics);
    summary.insert("hangs", t.hangs);
    summary.insert("silently wrong", t.silently_wrong);
    summary.insert("unclear errors", t.unclear_errors);
    summary.insert("inputs changed", t.inputs_changed);
    println!(
        "corruption campaign (seed {seed:#x}, {:.0} s): {} runs, {} clear errors, {} correct results, {} panics, {} hangs, {} silently wrong, {} unclear errors, {} inputs changed; peak memory {} MiB (limits: {} s, {} GiB address space per run)",
        started.elapsed().as_secs_f64(),
        t.runs,
        t.clear_errors,
        t.correct_results,
        t.panics,
        t.hangs,
        t.silently_wrong,
        t.unclear_errors,
        t.inputs_changed,
        peak_kib / 1024,
        TIME_LIMIT.as_secs(),
        MEMORY_LIMIT_BYTES >> 30
    );
    assert!(
        t.failures.is_empty(),
        "{} failures:\n{}",
        t.failures.len(),
        t.failures.join("\n\n")
    );
    assert_eq!(t.runs, t.clear_errors + t.correct_results, "{summary:?}");
}
