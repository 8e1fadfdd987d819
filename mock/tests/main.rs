//! The integration tests of `evshutter-mock`: one test binary (`autotests = false` in
//! Cargo.toml), one module per file here. Run one module with
//! `cargo test -p evshutter-mock --test main <module>::`.

mod prophesee;
mod replay;
