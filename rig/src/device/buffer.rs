//! A bounded pool of byte buffers, lent out to a consumer and returned when it drops them.
//!
//! Both transports the device traits must fit work this way: a USB bulk ring resubmits the
//! buffer a consumer gave back, and an Aravis stream wants its buffers pushed back after use. A
//! pool with a fixed number of buffers makes back-pressure visible: when the consumer holds them
//! all, the device has nowhere to put new data and must count it as lost (an overflow), exactly
//! as the hardware does.
use std::ops::Deref;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

struct PoolShared {
    free: Mutex<Vec<Vec<u8>>>,
    capacity: usize,
    buffer_bytes: usize,
    in_use: AtomicUsize,
}

/// A pool of at most `capacity` buffers of `buffer_bytes` reserved bytes each. Buffers are
/// allocated on first use and reused after that. Cloning the pool shares it.
#[derive(Clone)]
pub struct BufferPool {
    shared: Arc<PoolShared>,
}

impl std::fmt::Debug for BufferPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BufferPool")
            .field("capacity", &self.capacity())
            .field("in_use", &self.in_use())
            .field("buffer_bytes", &self.shared.buffer_bytes)
            .finish()
    }
}

impl BufferPool {
    /// `capacity` is at least 1.
    pub fn new(capacity: usize, buffer_bytes: usize) -> Self {
        Self {
            shared: Arc::new(PoolShared {
                free: Mutex::new(Vec::new()),
                capacity: capacity.max(1),
                buffer_bytes,
                in_use: AtomicUsize::new(0),
            }),
        }
    }

    /// An empty buffer (length 0, at least `buffer_bytes` reserved), or `None` when all
    /// `capacity` buffers are lent out.
    pub fn take(&self) -> Option<PooledBuffer> {
        let s = &self.shared;
        let reserved = s
            .in_use
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < s.capacity).then_some(n + 1)
            })
            .is_ok();
        if !reserved {
            return None;
        }
        let recycled = s.free.lock().unwrap_or_else(|e| e.into_inner()).pop();
        let data = recycled.unwrap_or_else(|| Vec::with_capacity(s.buffer_bytes));
        Some(PooledBuffer {
            data,
            pool: Some(Arc::clone(&self.shared)),
        })
    }

    pub fn capacity(&self) -> usize {
        self.shared.capacity
    }

    /// Buffers lent out now.
    pub fn in_use(&self) -> usize {
        self.shared.in_use.load(Ordering::Acquire)
    }

    /// Buffers that [`BufferPool::take`] can still hand out.
    pub fn available(&self) -> usize {
        self.capacity().saturating_sub(self.in_use())
    }

    pub fn buffer_bytes(&self) -> usize {
        self.shared.buffer_bytes
    }
}

/// Bytes lent by a [`BufferPool`] (or owned outright, see [`PooledBuffer::detached`]). Dropping
/// it gives the buffer back to its pool.
pub struct PooledBuffer {
    data: Vec<u8>,
    pool: Option<Arc<PoolShared>>,
}

impl PooledBuffer {
    /// A buffer that belongs to no pool (for sources that allocate per packet).
    pub fn detached(data: Vec<u8>) -> Self {
        Self { data, pool: None }
    }

    /// The bytes, for filling by a transport.
    pub fn as_mut_vec(&mut self) -> &mut Vec<u8> {
        &mut self.data
    }

    pub fn as_slice(&self) -> &[u8] {
        &self.data
    }

    /// Takes the bytes out; the pool gets a fresh allocation in their place later.
    pub fn into_vec(mut self) -> Vec<u8> {
        std::mem::take(&mut self.data)
    }
}

impl Deref for PooledBuffer {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.data
    }
}

impl std::fmt::Debug for PooledBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PooledBuffer")
            .field("len", &self.data.len())
            .field("pooled", &self.pool.is_some())
            .finish()
    }
}

impl Drop for PooledBuffer {
    fn drop(&mut self) {
        if let Some(pool) = self.pool.take() {
            let mut data = std::mem::take(&mut self.data);
            if data.capacity() > 0 {
                data.clear();
                pool.free
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(data);
            }
            pool.in_use.fetch_sub(1, Ordering::AcqRel);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pool_bounds_and_recycles() {
        let pool = BufferPool::new(2, 16);
        let mut a = pool.take().unwrap();
        a.as_mut_vec().extend_from_slice(b"abc");
        let ptr = a.as_slice().as_ptr();
        let b = pool.take().unwrap();
        assert!(pool.take().is_none(), "capacity is 2");
        assert_eq!((pool.in_use(), pool.available()), (2, 0));
        drop(a);
        assert_eq!(pool.in_use(), 1);
        let c = pool.take().unwrap();
        assert!(c.is_empty(), "a recycled buffer comes back empty");
        assert_eq!(c.as_mut_vec_ptr(), ptr, "and is the same allocation");
        drop((b, c));
        assert_eq!(pool.in_use(), 0);
        let d = pool.take().unwrap().into_vec();
        assert!(d.capacity() >= 16);
        assert_eq!(pool.in_use(), 0, "into_vec returns the slot");
        assert_eq!(&*PooledBuffer::detached(vec![1, 2]), &[1, 2]);
    }

    impl PooledBuffer {
        fn as_mut_vec_ptr(&self) -> *const u8 {
            self.data.as_ptr()
        }
    }
}
