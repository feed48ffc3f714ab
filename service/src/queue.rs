//! Which pair an annotator labels next: each pair to label goes to `overlap` people, in the
//! pool's order (a seeded shuffle, or the live tree's most uncertain first), never twice to one
//! person; a pair handed out is leased, and
//! a lease that runs out unanswered puts the pair back at the front of the queue. Pure
//! bookkeeping in memory, rebuilt from the database at start.

use std::collections::{HashMap, HashSet, VecDeque};

/// A pair handed out, until when.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lease {
    /// The pool pair.
    pub pair: usize,
    /// The lease runs out then (ms since the epoch).
    pub until_ms: i64,
}

/// One pool's queue.
#[derive(Debug, Clone)]
pub struct PairQueue {
    overlap: usize,
    lease_ms: i64,
    order: Vec<usize>,
    answered: Vec<u32>,
    leased: Vec<u32>,
    given: HashMap<i64, HashSet<usize>>,
    cursors: HashMap<i64, usize>,
    active: HashMap<(i64, usize), (i64, u64)>,
    handed: u64,
    expiries: VecDeque<(i64, i64, usize)>,
    returned: VecDeque<usize>,
}

impl PairQueue {
    /// A queue over the pairs in `order` (distinct indices below `pairs`, the pool's size):
    /// the pairs to hand out, in the order to hand them out.
    pub fn new(order: Vec<usize>, pairs: usize, overlap: usize, lease_ms: i64) -> Self {
        let n = pairs;
        Self {
            overlap,
            lease_ms,
            order,
            answered: vec![0; n],
            leased: vec![0; n],
            given: HashMap::new(),
            cursors: HashMap::new(),
            active: HashMap::new(),
            handed: 0,
            expiries: VecDeque::new(),
            returned: VecDeque::new(),
        }
    }

    /// Adds the pairs of `order` (new indices below `pairs`, the pool's new size) after the
    /// ones there: a pool that grew by a batch. Every annotator's place holds.
    pub fn extend(&mut self, order: Vec<usize>, pairs: usize) {
        self.answered.resize(pairs, 0);
        self.leased.resize(pairs, 0);
        self.order.extend(order);
    }

    /// Hands out pairs in a new order (a new tree's most uncertain first): every annotator's
    /// place starts over; pairs they had are still never given twice.
    pub fn reorder(&mut self, order: Vec<usize>) {
        self.order = order;
        self.cursors.clear();
    }

    fn open(&self, pair: usize, annotator: i64) -> bool {
        (self.answered[pair] + self.leased[pair]) < self.overlap as u32
            && !self
                .given
                .get(&annotator)
                .is_some_and(|g| g.contains(&pair))
    }

    /// Ends the leases that ran out by `now_ms`; their pairs go back to the front.
    pub fn expire(&mut self, now_ms: i64) {
        while let Some(&(until, annotator, pair)) = self.expiries.front() {
            if until > now_ms {
                break;
            }
            self.expiries.pop_front();
            if self.active.get(&(annotator, pair)).map(|v| v.0) == Some(until) {
                self.active.remove(&(annotator, pair));
                self.leased[pair] -= 1;
                self.returned.push_back(pair);
            }
        }
    }

    fn lease(&mut self, annotator: i64, pair: usize, until_ms: i64) {
        self.given.entry(annotator).or_default().insert(pair);
        self.leased[pair] += 1;
        self.handed += 1;
        self.active
            .insert((annotator, pair), (until_ms, self.handed));
        self.expiries.push_back((until_ms, annotator, pair));
    }

    fn take_new(&mut self, annotator: i64) -> Option<usize> {
        if let Some(k) = (0..self.returned.len()).find(|&k| self.open(self.returned[k], annotator))
        {
            return self.returned.remove(k);
        }
        let mut at = self.cursors.get(&annotator).copied().unwrap_or(0);
        while at < self.order.len() && !self.open(self.order[at], annotator) {
            at += 1;
        }
        // Past the end the place stays at the end: pairs added later start there.
        let pair = self.order.get(at).copied();
        self.cursors
            .insert(annotator, at + usize::from(pair.is_some()));
        pair
    }

    /// The pairs `annotator` holds (all of them), topped up to `want` with new ones when the
    /// queue has them; the new ones are returned second (to be stored before they are handed
    /// out).
    pub fn next(&mut self, annotator: i64, want: usize, now_ms: i64) -> (Vec<Lease>, Vec<usize>) {
        self.expire(now_ms);
        let mut mine: Vec<(u64, Lease)> = self
            .active
            .iter()
            .filter(|((a, _), _)| *a == annotator)
            .map(|(&(_, pair), &(until_ms, seq))| (seq, Lease { pair, until_ms }))
            .collect();
        mine.sort_by_key(|m| m.0);
        let mut held: Vec<Lease> = mine.into_iter().map(|m| m.1).collect();
        let mut fresh = Vec::new();
        while held.len() < want {
            let Some(pair) = self.take_new(annotator) else {
                break;
            };
            let until_ms = now_ms + self.lease_ms;
            self.lease(annotator, pair, until_ms);
            held.push(Lease { pair, until_ms });
            fresh.push(pair);
        }
        (held, fresh)
    }

    /// Takes back a pair just handed out whose assignment could not be stored: as if it had
    /// never been given to `annotator`.
    pub fn release(&mut self, annotator: i64, pair: usize) {
        if self.active.remove(&(annotator, pair)).is_some() {
            self.leased[pair] -= 1;
        }
        if let Some(g) = self.given.get_mut(&annotator) {
            g.remove(&pair);
        }
        self.returned.push_front(pair);
    }

    /// Whether `pair` was ever handed to `annotator` (the only pairs it may answer).
    pub fn was_given(&self, annotator: i64, pair: usize) -> bool {
        self.given
            .get(&annotator)
            .is_some_and(|g| g.contains(&pair))
    }

    /// Records `annotator`'s answer to `pair` (a skip counts toward no one's overlap: the pair
    /// goes back to the queue for someone else).
    pub fn answered(&mut self, annotator: i64, pair: usize, skip: bool) {
        if self.active.remove(&(annotator, pair)).is_some() {
            self.leased[pair] -= 1;
        }
        if skip {
            if self.open_for_anyone(pair) {
                self.returned.push_back(pair);
            }
        } else {
            self.answered[pair] += 1;
        }
    }

    fn open_for_anyone(&self, pair: usize) -> bool {
        (self.answered[pair] + self.leased[pair]) < self.overlap as u32
    }

    /// Undoes [`PairQueue::answered`] for an answer the database refused: the lease returns.
    pub fn unanswered(&mut self, annotator: i64, pair: usize, skip: bool, now_ms: i64) {
        if !skip {
            self.answered[pair] = self.answered[pair].saturating_sub(1);
        }
        self.returned.retain(|&p| p != pair);
        self.lease(annotator, pair, now_ms + self.lease_ms);
    }

    /// Rebuilds the state from what is stored: every assignment (annotator, pair, when) and
    /// every answer (annotator, pair, skipped). Leases still running at `now_ms` hold.
    pub fn restore(
        &mut self,
        assignments: &[(i64, usize, i64)],
        answers: &[(i64, usize, bool)],
        now_ms: i64,
    ) {
        let done: HashSet<(i64, usize)> = answers.iter().map(|&(a, p, _)| (a, p)).collect();
        let mut running: Vec<(i64, i64, usize)> = Vec::new();
        for &(a, p, at) in assignments {
            self.given.entry(a).or_default().insert(p);
            if !done.contains(&(a, p)) && at + self.lease_ms > now_ms {
                running.push((at + self.lease_ms, a, p));
            }
        }
        running.sort_unstable();
        for (until, a, p) in running {
            self.lease(a, p, until);
        }
        for &(a, p, skip) in answers {
            self.given.entry(a).or_default().insert(p);
            if !skip {
                self.answered[p] += 1;
            }
        }
    }

    /// Pairs answered by fewer than `overlap` people.
    pub fn pairs_open(&self) -> usize {
        self.answered
            .iter()
            .filter(|&&n| (n as usize) < self.overlap)
            .count()
    }

    /// How many pairs it hands out.
    pub fn to_label(&self) -> usize {
        self.order.len()
    }

    /// How many pairs are leased now.
    pub fn leases(&self) -> usize {
        self.active.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pair_goes_to_overlap_people_and_never_twice_to_one() {
        let mut q = PairQueue::new(vec![2, 0, 1], 3, 2, 1000);
        let (a, fresh) = q.next(1, 2, 0);
        assert_eq!(a.iter().map(|l| l.pair).collect::<Vec<_>>(), vec![2, 0]);
        assert_eq!(fresh, vec![2, 0]);
        // Asking again gives the same leases, nothing new.
        let (again, fresh) = q.next(1, 2, 10);
        assert_eq!(again, a);
        assert!(fresh.is_empty());
        let (b, _) = q.next(2, 3, 20);
        assert_eq!(b.iter().map(|l| l.pair).collect::<Vec<_>>(), vec![2, 0, 1]);
        // Pairs 2 and 0 are full (two leases each); the third person gets only pair 1.
        let (c, _) = q.next(3, 3, 30);
        assert_eq!(c.iter().map(|l| l.pair).collect::<Vec<_>>(), vec![1]);
        q.answered(1, 2, false);
        q.answered(1, 0, true); // a skip: pair 0 needs someone else
                                // Person 1 had pairs 2 and 0; pair 1 is leased to two others: nothing for them now.
        let (a2, _) = q.next(1, 2, 40);
        assert!(a2.is_empty());
        let (c2, fresh) = q.next(3, 3, 50);
        assert_eq!(fresh, vec![0]);
        assert_eq!(c2.len(), 2);
        assert!(q.was_given(1, 0) && !q.was_given(3, 2));
    }

    #[test]
    fn a_lease_that_runs_out_puts_its_pair_back_first() {
        let mut q = PairQueue::new(vec![0, 1, 2, 3], 4, 1, 100);
        let (a, _) = q.next(1, 1, 0);
        assert_eq!(a[0].pair, 0);
        let (b, _) = q.next(2, 1, 50);
        assert_eq!(b[0].pair, 1);
        // At 100 person 1's lease ends: pair 0 goes to the next asker, not to person 1 again.
        let (c, _) = q.next(3, 1, 100);
        assert_eq!(c[0].pair, 0);
        let (a2, _) = q.next(1, 1, 101);
        assert_eq!(a2[0].pair, 2);
        // Person 1 may still answer pair 0 (it was theirs); the count goes past nobody's lease.
        assert!(q.was_given(1, 0));
        q.answered(1, 0, false);
        assert_eq!(q.pairs_open(), 3);
    }

    #[test]
    fn a_grown_queue_hands_out_the_new_pairs_after_the_old() {
        let mut q = PairQueue::new(vec![1, 0], 2, 1, 1000);
        let (a, _) = q.next(1, 5, 0);
        assert_eq!(a.len(), 2);
        q.answered(1, 1, false);
        q.answered(1, 0, false);
        // Asking past the end, twice, loses no place.
        assert!(q.next(1, 5, 10).0.is_empty());
        assert!(q.next(1, 5, 11).0.is_empty());
        q.extend(vec![3, 2], 4);
        let (b, fresh) = q.next(1, 5, 20);
        assert_eq!(fresh, vec![3, 2]);
        assert_eq!(b.len(), 2);
        assert_eq!((q.to_label(), q.pairs_open()), (4, 2));
    }

    #[test]
    fn restore_rebuilds_leases_and_counts() {
        let mut q = PairQueue::new(vec![0, 1, 2], 3, 1, 100);
        q.restore(&[(1, 0, 0), (1, 1, 50), (2, 2, 10)], &[(1, 0, false)], 120);
        // Pair 1's lease (from 50) runs until 150; pair 2's ran out at 110.
        assert_eq!(q.leases(), 1);
        let (a, fresh) = q.next(1, 2, 120);
        assert_eq!(a.iter().map(|l| l.pair).collect::<Vec<_>>(), vec![1, 2]);
        assert_eq!(fresh, vec![2]);
        let (b, _) = q.next(2, 1, 120);
        assert!(b.is_empty(), "pair 2 was person 2's once: never again");
    }
}
