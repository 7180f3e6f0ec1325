//! Large `f64` buffers on 2 MiB pages, kept in a pool across calls.
//!
//! Why: the E-step reads its tables (`T_x` and its counts, 1 MiB each at the benchmark's
//! size) at random. On 4 KiB pages the call's time depended on where a process's pages
//! happened to lie, for the life of the process: twelve 1-thread processes took 8.6-14.8 ms
//! a call (median 10.7), and twelve of this build 6.4-10.6 ms (median 6.7), faster in every
//! pair (benchmarks/RESULTS.md, E-step; glibc's `GLIBC_TUNABLES=glibc.malloc.hugetlb=1` on
//! the old build showed the same, median 8.1 against 11.7 ms). A 2 MiB page is
//! contiguous, so a table's lines spread evenly over the cache's sets, and a few TLB
//! entries cover every table. The pool keeps the blocks mapped between calls, so their
//! pages are faulted in once, not once a call.
//!
//! Buffers below [`HUGE_FROM`] bytes are ordinary heap memory. Elsewhere than on Linux the
//! blocks are ordinary aligned allocations (the advice is Linux's).

use std::alloc::{alloc, dealloc, Layout};
use std::ops::{Deref, DerefMut};
use std::ptr::NonNull;
use std::sync::{Mutex, PoisonError};

/// The size and alignment of a huge page.
const HUGE: usize = 2 << 20;

/// Buffers of at least this many bytes come from the pool.
pub(crate) const HUGE_FROM: usize = 128 << 10;

/// Idle blocks the pool keeps, in bytes; more are returned to the system.
const POOL_BYTES: usize = 64 << 20;

/// A growable run of `f64`s, like a `Vec<f64>` with the few methods the kernels use.
pub(crate) struct BigBuf {
    ptr: NonNull<f64>,
    len: usize,
    cap: usize,
    /// Whether the memory is a pool block (else a `Vec`'s allocation).
    pooled: bool,
}

// SAFETY: a `BigBuf` owns its memory exclusively, as a `Vec<f64>` does.
unsafe impl Send for BigBuf {}
// SAFETY: shared access only reads, as for a `Vec<f64>`.
unsafe impl Sync for BigBuf {}

impl BigBuf {
    /// An empty buffer with room for `cap` values. Its spare room holds old values of the
    /// pool (never uninitialised memory); `push` and `extend` overwrite it.
    pub fn with_capacity(cap: usize) -> Self {
        Self::pooled(cap).unwrap_or_else(|| Self::from(Vec::with_capacity(cap)))
    }

    /// `len` zeros.
    pub fn zeroed(len: usize) -> Self {
        match Self::pooled(len) {
            Some(mut b) => {
                // SAFETY: the block holds `cap >= len` initialised values.
                unsafe { std::ptr::write_bytes(b.ptr.as_ptr(), 0, len) };
                b.len = len;
                b
            }
            None => Self::from(vec![0.0; len]),
        }
    }

    /// An empty pool block of at least `cap` values, when `cap` values are worth one and the
    /// system has one to give.
    fn pooled(cap: usize) -> Option<Self> {
        if cap.saturating_mul(8) < HUGE_FROM {
            return None;
        }
        let (ptr, cap) = pool_take(cap)?;
        Some(BigBuf {
            ptr,
            len: 0,
            cap,
            pooled: true,
        })
    }

    pub fn push(&mut self, v: f64) {
        if self.len == self.cap {
            self.grow(self.len + 1);
        }
        // SAFETY: `len < cap` after the growth.
        unsafe { self.ptr.as_ptr().add(self.len).write(v) };
        self.len += 1;
    }

    pub fn extend<I: IntoIterator<Item = f64>>(&mut self, it: I) {
        for v in it {
            self.push(v);
        }
    }

    /// Room for at least `need` values (the kernels reserve what they need, so this is the
    /// rare path): a new buffer, the values copied over.
    #[cold]
    fn grow(&mut self, need: usize) {
        let mut bigger = Self::with_capacity(need.max(2 * self.cap).max(8));
        bigger.len = self.len;
        // SAFETY: both hold at least `len` values; they do not overlap.
        unsafe { std::ptr::copy_nonoverlapping(self.ptr.as_ptr(), bigger.ptr.as_ptr(), self.len) };
        std::mem::swap(self, &mut bigger);
    }
}

impl From<Vec<f64>> for BigBuf {
    fn from(v: Vec<f64>) -> Self {
        let mut v = std::mem::ManuallyDrop::new(v);
        BigBuf {
            // SAFETY: a `Vec`'s pointer is never null (dangling when it has no capacity).
            ptr: unsafe { NonNull::new_unchecked(v.as_mut_ptr()) },
            len: v.len(),
            cap: v.capacity(),
            pooled: false,
        }
    }
}

impl Drop for BigBuf {
    fn drop(&mut self) {
        if self.pooled {
            pool_give(self.ptr, self.cap);
        } else {
            // SAFETY: the parts came from a `Vec<f64>` (`f64` needs no drop, so length 0).
            drop(unsafe { Vec::from_raw_parts(self.ptr.as_ptr(), 0, self.cap) });
        }
    }
}

impl Deref for BigBuf {
    type Target = [f64];
    #[inline(always)]
    fn deref(&self) -> &[f64] {
        // SAFETY: `len` initialised values at `ptr`, owned by `self`.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl DerefMut for BigBuf {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `deref`, and `&mut self` is exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl<'a> IntoIterator for &'a BigBuf {
    type Item = &'a f64;
    type IntoIter = std::slice::Iter<'a, f64>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl std::fmt::Debug for BigBuf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// Idle blocks: `(pointer, values)`, each `values * 8` bytes, a multiple of [`HUGE`].
struct Pool {
    blocks: Vec<(usize, usize)>,
    bytes: usize,
}

static POOL: Mutex<Pool> = Mutex::new(Pool {
    blocks: Vec::new(),
    bytes: 0,
});

fn pool() -> std::sync::MutexGuard<'static, Pool> {
    // The pool's state is consistent between statements, so a panic elsewhere leaves it whole.
    POOL.lock().unwrap_or_else(PoisonError::into_inner)
}

fn layout(values: usize) -> Option<Layout> {
    Layout::from_size_align(values.checked_mul(8)?, HUGE).ok()
}

/// The smallest idle block of at least `cap` values, or a new one; `None` if the system has
/// none to give (the caller then uses the heap).
fn pool_take(cap: usize) -> Option<(NonNull<f64>, usize)> {
    {
        let mut p = pool();
        let best = (p.blocks.iter().enumerate())
            .filter(|(_, &(_, n))| n >= cap)
            .min_by_key(|(_, &(_, n))| n)
            .map(|(i, _)| i);
        if let Some(i) = best {
            let (ptr, n) = p.blocks.swap_remove(i);
            p.bytes -= n * 8;
            return Some((NonNull::new(ptr as *mut f64)?, n));
        }
    }
    let bytes = cap.checked_mul(8)?.checked_next_multiple_of(HUGE)?;
    let lay = layout(bytes / 8)?;
    // SAFETY: the layout has a non-zero size (`cap * 8 >= HUGE_FROM`).
    let raw = unsafe { alloc(lay) };
    let ptr = NonNull::new(raw as *mut f64)?;
    advise_huge(raw, bytes);
    // The first touch, after the advice: the pages come in as huge ones. Zeroing also makes
    // every value initialised, as `Deref` and `with_capacity` promise.
    // SAFETY: `bytes` bytes at `raw` were just allocated.
    unsafe { std::ptr::write_bytes(raw, 0, bytes) };
    Some((ptr, bytes / 8))
}

fn pool_give(ptr: NonNull<f64>, values: usize) {
    let mut p = pool();
    if p.bytes + values * 8 <= POOL_BYTES {
        p.blocks.push((ptr.as_ptr() as usize, values));
        p.bytes += values * 8;
        return;
    }
    drop(p);
    if let Some(lay) = layout(values) {
        // SAFETY: the block was allocated by `pool_take` with this layout.
        unsafe { dealloc(ptr.as_ptr() as *mut u8, lay) };
    }
}

/// Ask Linux to back `bytes` bytes at `p` (2 MiB aligned) with huge pages; a hint only.
fn advise_huge(p: *mut u8, bytes: usize) {
    #[cfg(target_os = "linux")]
    // SAFETY: madvise only advises on a range this process owns; a failure changes nothing.
    unsafe {
        libc::madvise(p as *mut libc::c_void, bytes, libc::MADV_HUGEPAGE);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (p, bytes);
}

#[cfg(test)]
mod tests {
    use super::{BigBuf, HUGE, HUGE_FROM};

    #[test]
    fn behaves_as_a_vec_on_both_paths() {
        for n in [0, 3, HUGE_FROM / 8 - 1, HUGE_FROM / 8, HUGE / 8 + 5] {
            let mut b = BigBuf::with_capacity(n);
            b.extend((0..n).map(|i| i as f64));
            b.push(-1.0); // past the reserved room: the growth path
            let want: Vec<f64> = (0..n).map(|i| i as f64).chain([-1.0]).collect();
            assert_eq!(&b[..], &want[..]);
            let z = BigBuf::zeroed(n);
            assert_eq!(z.len(), n);
            assert!(z.iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn a_pooled_block_is_reused_and_zeroed_again() {
        let n = HUGE / 8;
        let mut a = BigBuf::zeroed(n);
        a.iter_mut().for_each(|v| *v = 7.0);
        let p = a.as_ptr() as usize;
        assert_eq!(p % HUGE, 0, "pool blocks are 2 MiB aligned");
        drop(a);
        // Other tests may take the block meanwhile; either way the new buffer is all zeros.
        let b = BigBuf::zeroed(n);
        assert!(b.iter().all(|&v| v == 0.0));
        assert_eq!(b.as_ptr() as usize % HUGE, 0);
    }

    #[test]
    fn buffers_cross_threads() {
        let bufs: Vec<BigBuf> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|i| {
                    s.spawn(move || {
                        let mut b = BigBuf::zeroed(HUGE / 8);
                        b[0] = i as f64;
                        b
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let firsts: Vec<f64> = bufs.iter().map(|b| b[0]).collect();
        assert_eq!(firsts, vec![0.0, 1.0, 2.0, 3.0]);
    }
}
