//! A bounded single-producer single-consumer ring of `Copy` records: the real-time loop pushes
//! without blocking or allocating, another thread pops. A full ring refuses the record (the
//! caller counts the drop) instead of waiting.

use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

struct Shared<T> {
    slots: Box<[UnsafeCell<MaybeUninit<T>>]>,
    head: AtomicUsize,
    tail: AtomicUsize,
    dropped: AtomicU64,
}

// SAFETY: a slot is written only by the producer while it is outside [tail, head) and read only
// by the consumer while it is inside; the head/tail atomics (release/acquire) order the accesses.
unsafe impl<T: Copy + Send> Sync for Shared<T> {}
unsafe impl<T: Copy + Send> Send for Shared<T> {}

/// The pushing end (the real-time loop).
pub struct Producer<T> {
    shared: Arc<Shared<T>>,
}

/// The popping end (the writer thread).
pub struct Consumer<T> {
    shared: Arc<Shared<T>>,
}

/// A ring with room for `capacity` records (at least 2; rounded up to a power of two).
///
/// ```
/// let (mut tx, mut rx) = selfmotion_server::ring::ring::<u32>(4);
/// assert!(tx.push(1).is_ok());
/// assert_eq!(rx.pop(), Some(1));
/// assert_eq!(rx.pop(), None);
/// ```
pub fn ring<T: Copy + Send>(capacity: usize) -> (Producer<T>, Consumer<T>) {
    let capacity = capacity.max(2).next_power_of_two();
    let slots = (0..capacity)
        .map(|_| UnsafeCell::new(MaybeUninit::uninit()))
        .collect();
    let shared = Arc::new(Shared {
        slots,
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
        dropped: AtomicU64::new(0),
    });
    (
        Producer {
            shared: shared.clone(),
        },
        Consumer { shared },
    )
}

impl<T: Copy + Send> Producer<T> {
    /// Appends a record; when the ring is full the record is dropped, counted, and returned.
    pub fn push(&mut self, value: T) -> Result<(), T> {
        self.push_quietly(value).inspect_err(|_| {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        })
    }

    /// Appends a record; when the ring is full it is returned without counting a drop (the
    /// caller will try again).
    pub fn push_quietly(&mut self, value: T) -> Result<(), T> {
        let s = &*self.shared;
        let head = s.head.load(Ordering::Relaxed);
        let tail = s.tail.load(Ordering::Acquire);
        if head.wrapping_sub(tail) == s.slots.len() {
            return Err(value);
        }
        // SAFETY: the slot at `head` is outside [tail, head): the consumer does not touch it.
        unsafe { (*s.slots[head & (s.slots.len() - 1)].get()).write(value) };
        s.head.store(head.wrapping_add(1), Ordering::Release);
        Ok(())
    }

    /// Records dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }
}

impl<T: Copy + Send> Consumer<T> {
    /// The oldest record, if any.
    pub fn pop(&mut self) -> Option<T> {
        let s = &*self.shared;
        let tail = s.tail.load(Ordering::Relaxed);
        let head = s.head.load(Ordering::Acquire);
        if tail == head {
            return None;
        }
        // SAFETY: the slot at `tail` is inside [tail, head): written and published by the producer.
        let value = unsafe { (*s.slots[tail & (s.slots.len() - 1)].get()).assume_init() };
        s.tail.store(tail.wrapping_add(1), Ordering::Release);
        Some(value)
    }

    /// Records dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Whether the producer is gone (all records it pushed can still be popped).
    pub fn producer_gone(&self) -> bool {
        Arc::strong_count(&self.shared) == 1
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
