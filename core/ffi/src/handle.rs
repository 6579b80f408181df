//! The pipeline in caller storage: a fixed-size, 8-byte-aligned opaque struct the C side
//! declares (static, on its stack or in its own pool), so construction allocates nothing.
//!
//! Inside is a magic word, the addresses of the model blobs (for the overlap check) and the
//! core's `Pipeline<'static>`. The `'static` is this interface's contract, not Rust's
//! proof: the blobs must outlive the handle (see `RegolithBlob`).

use crate::boundary::{region, Region};
use crate::config::{to_core, RegolithConfig};
use crate::status::{report, Fault, RegolithBufferKind, RegolithErrorDetail, RegolithStatus};
use core::mem::{align_of, size_of};
use regolith_core::pipeline::Pipeline;

/// 64-bit words of `RegolithPipeline`.
pub const REGOLITH_PIPELINE_WORDS: usize = 256;

/// Storage for one pipeline. Opaque: only `regolith_pipeline_init` writes it. May be
/// copied (it holds no pointer into itself); not to be used by two threads at once.
#[repr(C)]
pub struct RegolithPipeline {
    /// Opaque.
    pub opaque: [u64; REGOLITH_PIPELINE_WORDS],
}

/// "regolith" in ASCII: the storage holds a pipeline.
const MAGIC: u64 = 0x7265_676f_6c69_7468;

#[repr(C)]
pub(crate) struct Inner {
    magic: u64,
    /// Start and byte length of each blob (zero length: unused).
    blobs: [(usize, usize); 2],
    pub pipeline: Pipeline<'static>,
}

const _: () = {
    assert!(size_of::<Inner>() <= size_of::<RegolithPipeline>());
    assert!(align_of::<Inner>() <= align_of::<RegolithPipeline>());
};

impl Inner {
    /// The blobs as regions, for the overlap check.
    pub(crate) fn blob_regions(&self) -> [Region; 2] {
        self.blobs.map(|(start, bytes)| Region {
            start,
            bytes,
            kind: RegolithBufferKind::Model,
            written: false,
        })
    }
}

/// Builds the core pipeline from a C config.
///
/// # Safety
/// `config` is NULL (refused) or valid for reading one initialised `RegolithConfig`; the
/// blobs it names satisfy `RegolithBlob`'s contract for as long as the result is used.
pub(crate) unsafe fn build(config: *const RegolithConfig) -> Result<Pipeline<'static>, Fault> {
    let r = region(config, 1, RegolithBufferKind::Config, false)?;
    // SAFETY: checked non-null and aligned; initialised and valid for reads (contract).
    let c = unsafe { crate::boundary::slice(config, &r) }
        .first()
        .ok_or(Fault::at(
            RegolithStatus::NullPointer,
            RegolithBufferKind::Config,
            "null pointer",
        ))?;
    // SAFETY: the blob contract is this function's.
    let core: regolith_core::pipeline::PipelineConfig<'static> = unsafe { to_core(c) }?;
    Ok(Pipeline::new(&core)?)
}

/// Validates `config` and the model blobs (each blob's CRC, tables, arena plan, shapes and
/// heads) and builds the pipeline in `*pipeline`. Nothing is allocated.
///
/// The blobs are not copied: they must stay valid, in place and unchanged until
/// `regolith_pipeline_release(pipeline)` (the per-frame CRC re-check detects a change, but
/// a change is outside this contract: it stands for a memory upset, not an update).
///
/// # Safety
/// `config` valid for reading one initialised `RegolithConfig`, its blobs as above;
/// `pipeline` valid for writing one `RegolithPipeline`; `detail` NULL or valid for one
/// write.
#[no_mangle]
pub unsafe extern "C" fn regolith_pipeline_init(
    config: *const RegolithConfig,
    pipeline: *mut RegolithPipeline,
    detail: *mut RegolithErrorDetail,
) -> RegolithStatus {
    let result = (|| {
        region(pipeline, 1, RegolithBufferKind::Pipeline, true)?;
        // SAFETY: the config and blob contracts are this function's.
        let p = unsafe { build(config) }?;
        let mut blobs = [(0usize, 0usize); 2];
        for (b, (_, view)) in blobs.iter_mut().zip(p.models().into_iter().flatten()) {
            *b = (view.bytes().as_ptr() as usize, view.bytes().len());
        }
        let inner = Inner {
            magic: MAGIC,
            blobs,
            pipeline: p,
        };
        // SAFETY: `pipeline` is non-null and aligned for `RegolithPipeline` (checked), whose
        // size and alignment cover `Inner` (asserted at compile time); valid for writes by
        // the contract. `write` does not read or drop the old contents (a `Pipeline` has no
        // destructor).
        unsafe { pipeline.cast::<Inner>().write(inner) };
        Ok(())
    })();
    // SAFETY: `detail` is NULL or valid for one write (contract).
    unsafe { report(result, detail) }
}

/// Marks `*pipeline` as no longer holding a pipeline; afterwards the blobs may be freed.
/// NULL is ignored. Nothing else needs releasing.
///
/// # Safety
/// `pipeline` is NULL or valid for writing one `RegolithPipeline`.
#[no_mangle]
pub unsafe extern "C" fn regolith_pipeline_release(pipeline: *mut RegolithPipeline) {
    if !pipeline.is_null() && pipeline.is_aligned() {
        // SAFETY: non-null and aligned (checked), valid for writes (contract); the magic
        // word is the storage's first word.
        unsafe { pipeline.cast::<u64>().write(0) };
    }
}

/// The pipeline in `*pipeline`, if initialised.
///
/// # Safety
/// `pipeline` is NULL (refused) or valid for reads and writes of one `RegolithPipeline`
/// that is either initialised by `regolith_pipeline_init` or holds any other initialised
/// bytes (zero-filled, released), with no other reference to it for `'a`.
pub(crate) unsafe fn access<'a>(pipeline: *mut RegolithPipeline) -> Result<&'a mut Inner, Fault> {
    region(pipeline, 1, RegolithBufferKind::Pipeline, true)?;
    // SAFETY: non-null and aligned (checked); initialised bytes (contract).
    let magic = unsafe { pipeline.cast::<u64>().read() };
    if magic != MAGIC {
        let text = "pipeline storage not initialised by regolith_pipeline_init";
        return Err(Fault::at(
            RegolithStatus::NotInitialised,
            RegolithBufferKind::Pipeline,
            text,
        ));
    }
    // SAFETY: the magic word says `regolith_pipeline_init` wrote an `Inner` here (and
    // nothing but it writes that word); aligned and exclusive by the contract.
    Ok(unsafe { &mut *pipeline.cast::<Inner>() })
}
