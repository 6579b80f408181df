//! C interface to the regolith-core hybrid pipeline, for flight software (F Prime, cFS).
//!
//! The C side includes `include/regolith.h` (generated from this crate by cbindgen, see
//! `tests/header.rs`) and links `libregolith_ffi.a`. Use:
//!
//! 1. `regolith_config_default(&cfg)`, then set the camera, grid and model blobs;
//! 2. `regolith_sizes(&cfg, &sizes, &err)`: every buffer's element count and bytes, and the
//!    whole frame's working memory, before the first frame;
//! 3. `regolith_pipeline_init(&cfg, &pipeline, &err)` into a caller-owned
//!    `RegolithPipeline` (fixed size, no allocation);
//! 4. per frame, `regolith_process(&pipeline, &frame, &buffers, &report, &err)` on caller
//!    buffers of those sizes.
//!
//! Every function returns a `RegolithStatus` and, where the caller passes one, fills a
//! `RegolithErrorDetail` (which buffer, expected and actual lengths, which model, the two
//! CRCs, and the core's message as text).
//!
//! Lifetimes: a Rust `Pipeline<'m>` borrows its model blobs for `'m`. Here the borrow is
//! made from the caller's pointers at `regolith_pipeline_init` and lives in the caller's
//! `RegolithPipeline` storage, so the contract moves to the C side: the blobs must stay
//! valid and in place until `regolith_pipeline_release` (or until the storage is reused).
//! The pipeline itself holds no pointer into its own storage, so the storage may be copied.
//!
//! `unsafe` appears only where a C pointer becomes a Rust reference: the `extern "C"`
//! functions, after the checks of `boundary.rs`; the pipeline storage (`handle.rs`); the
//! parts of the scratch block (`process.rs`). Each block states its `// SAFETY:` argument
//! (`clippy::undocumented_unsafe_blocks` is denied); the core stays `forbid(unsafe_code)`.
//! Null, misaligned, too-short and overlapping buffers are refused with a status, never
//! dereferenced.
//!
//! Panics: the code is `no_std` and allocation-free (no `alloc`); nothing here or in the
//! core is meant to panic (the core's no-panic guarantee; this crate indexes only through
//! checked accessors). A static library still needs a panic handler. With the default `std`
//! feature (hosted targets: Linux, RTEMS, VxWorks) std provides it, so the C program links
//! the libraries rustc's `--print native-static-libs` lists (with glibc, `-lpthread -ldl
//! -lm` besides libc, as `scripts/ffi_check.sh` links); a panic would abort the process,
//! since it cannot unwind through an `extern "C"` function. Without `std` (bare metal), the crate's
//! handler calls `void regolith_panic_handler(void)`, which the integrator defines (enter a
//! safe mode, reset); it must not return.

#![no_std]
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]
#![deny(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

mod boundary;
mod config;
mod handle;
mod process;
mod sizes;
mod status;

pub use config::{
    regolith_config_default, RegolithAggregation, RegolithBlob, RegolithConfig, RegolithModels,
    RegolithOneSided, REGOLITH_CLASS_VETO_OFF, REGOLITH_MAX_CLASSES,
};
pub use handle::{
    regolith_pipeline_init, regolith_pipeline_release, RegolithPipeline, REGOLITH_PIPELINE_WORDS,
};
pub use process::{regolith_process, RegolithBuffers, RegolithFrame, RegolithReport};
pub use sizes::{regolith_sizes, RegolithSizes, REGOLITH_GRID_LAYERS, REGOLITH_SCRATCH_ALIGN};
pub use status::{
    regolith_error_message, RegolithBufferKind, RegolithErrorDetail, RegolithModelSlot,
    RegolithStatus, REGOLITH_MESSAGE_LEN,
};

#[cfg(all(not(feature = "std"), not(test)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    extern "C" {
        fn regolith_panic_handler() -> !;
    }
    // SAFETY: `regolith_panic_handler` is the integrator's function (see the crate docs),
    // takes nothing and does not return; no Rust state is handed over.
    unsafe { regolith_panic_handler() }
}
