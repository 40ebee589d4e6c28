//! The single-producer single-consumer queue between the control loop and the threads it feeds
//! (the MCAP writer, the status reporter): [`rtrb`]'s wait-free ring, plus a shared count of the
//! records dropped because it was full. Pushing never blocks and never allocates.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use rtrb::{PushError, RingBuffer};

/// The pushing end (the control loop).
pub struct Producer<T> {
    inner: rtrb::Producer<T>,
    dropped: Arc<AtomicU64>,
}

/// The popping end (the writer thread).
pub struct Consumer<T> {
    inner: rtrb::Consumer<T>,
    dropped: Arc<AtomicU64>,
}

/// A ring with room for `capacity` records (at least 2).
pub fn ring<T: Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let (producer, consumer) = RingBuffer::new(capacity.max(2));
    let dropped = Arc::new(AtomicU64::new(0));
    (
        Producer {
            inner: producer,
            dropped: dropped.clone(),
        },
        Consumer {
            inner: consumer,
            dropped,
        },
    )
}

impl<T: Send> Producer<T> {
    /// Appends a record; when the ring is full the record is dropped, counted, and returned.
    pub fn push(&mut self, value: T) -> Result<(), T> {
        self.push_quietly(value).inspect_err(|_| {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        })
    }

    /// Appends a record; when the ring is full it is returned without counting a drop (the
    /// caller will try again).
    pub fn push_quietly(&mut self, value: T) -> Result<(), T> {
        self.inner.push(value).map_err(|PushError::Full(v)| v)
    }

    /// Records dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl<T: Send> Consumer<T> {
    /// The oldest record, if any.
    pub fn pop(&mut self) -> Option<T> {
        self.inner.pop().ok()
    }

    /// Records dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Whether the producer is gone (all records it pushed can still be popped).
    pub fn producer_gone(&self) -> bool {
        self.inner.is_abandoned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_ring_drops_and_counts() {
        let (mut tx, mut rx) = ring::<u64>(4);
        for i in 0..4 {
            tx.push(i).unwrap();
        }
        assert_eq!(tx.push(99), Err(99));
        assert_eq!(tx.dropped(), 1);
        assert_eq!(
            (0..4).map(|_| rx.pop().unwrap()).collect::<Vec<_>>(),
            vec![0, 1, 2, 3]
        );
        assert_eq!(rx.pop(), None);
    }

    #[test]
    fn threads_see_every_record_in_order() {
        let (mut tx, mut rx) = ring::<u64>(64);
        let n = 200_000u64;
        let producer = std::thread::spawn(move || {
            let mut i = 0;
            while i < n {
                if tx.push(i).is_ok() {
                    i += 1;
                }
            }
        });
        let mut expected = 0;
        while expected < n {
            if let Some(v) = rx.pop() {
                assert_eq!(v, expected);
                expected += 1;
            }
        }
        producer.join().unwrap();
        assert!(rx.producer_gone());
    }
}
