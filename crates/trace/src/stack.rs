//! The traversal stack: children waiting to be visited, in slots that are not initialized
//! before use.
//!
//! # Why this representation?
//!
//! A query's stack is an array on the call stack (or on the heap for trees too deep for it,
//! `crate::scene`). Initializing its 128 entries for every ray was a `memset` of 1.5 KB under
//! every closest hit: 1.3% of the CPU of a whole bake (a profile of the 2CylinderEngine's
//! preview), for slots most rays never reach. The slots are therefore `MaybeUninit`, and this
//! type keeps the one invariant that makes reading them sound: the slots below `top` are
//! initialized. It is the crate's one `unsafe` outside [`crate::simd`].

#![allow(unsafe_code)]

use std::mem::MaybeUninit;

/// A child waiting on the traversal stack: its entry distance, and what it is.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Entry {
    pub t: f32,
    /// Node index (inner child) or first triangle (leaf).
    pub child: u32,
    /// 0 for an inner child, else the leaf's triangle count.
    pub count: u32,
}

/// A stack of [`Entry`] over borrowed slots. Pushing past the last slot panics (the scene sizes
/// the slots for its tree's depth).
pub(crate) struct Stack<'a> {
    slots: &'a mut [MaybeUninit<Entry>],
    /// Invariant: `slots[..top]` are initialized.
    top: usize,
}

impl<'a> Stack<'a> {
    /// An empty stack over `slots`.
    #[inline(always)]
    pub fn new(slots: &'a mut [MaybeUninit<Entry>]) -> Self {
        Self { slots, top: 0 }
    }

    /// Entries on the stack.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.top
    }

    /// Pushes `e` on top.
    #[inline(always)]
    pub fn push(&mut self, e: Entry) {
        self.slots[self.top].write(e);
        self.top += 1;
    }

    /// Removes and returns the top entry.
    #[inline(always)]
    pub fn pop(&mut self) -> Option<Entry> {
        if self.top == 0 {
            return None;
        }
        self.top -= 1;
        // SAFETY: `top` was initialized (the invariant held for the old `top`).
        Some(unsafe { self.slots[self.top].assume_init_read() })
    }

    /// Pushes `e` into the run of entries from `base` to the top, which is sorted by decreasing
    /// `t`, at its place in that order (after the entries not nearer than it).
    #[inline(always)]
    pub fn insert_sorted(&mut self, base: usize, e: Entry) {
        let mut j = self.top;
        while j > base {
            // SAFETY: `j - 1 < top`, initialized.
            let below = unsafe { self.slots[j - 1].assume_init_read() };
            if below.t < e.t {
                self.slots[j].write(below);
                j -= 1;
            } else {
                break;
            }
        }
        self.slots[j].write(e);
        self.top += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(t: f32, child: u32) -> Entry {
        Entry { t, child, count: 0 }
    }

    /// A run sorted in pops nearest first, ties the later insert first (`insert_sorted` moves
    /// only strictly nearer entries up, so an equal one stays below the new entry); an entry
    /// below the run stays where it was; an empty stack pops `None`.
    #[test]
    fn sorted_runs_pop_nearest_first() {
        let mut slots = [const { MaybeUninit::uninit() }; 16];
        let mut stack = Stack::new(&mut slots);
        stack.push(entry(9.0, 100));
        let base = stack.len();
        for (i, t) in [3.0, 1.0, 5.0, 1.0, 4.0].into_iter().enumerate() {
            stack.insert_sorted(base, entry(t, i as u32));
        }
        let popped: Vec<(f32, u32)> = std::iter::from_fn(|| stack.pop())
            .map(|e| (e.t, e.child))
            .collect();
        assert_eq!(
            popped,
            [(1.0, 3), (1.0, 1), (3.0, 0), (4.0, 4), (5.0, 2), (9.0, 100)]
        );
        assert!(stack.pop().is_none());
    }

    /// Pushing past the slots panics instead of writing out of bounds.
    #[test]
    #[should_panic]
    fn overflow_panics() {
        let mut slots = [const { MaybeUninit::uninit() }; 2];
        let mut stack = Stack::new(&mut slots);
        for i in 0..3 {
            stack.push(entry(0.0, i));
        }
    }
}
