//! The springs of the pair pass's blocks, one piece per block, as an indexed parallel iterator
//! that allocates nothing.
//!
//! A block's pairs, hence its springs, are contiguous in the neighbour list, but their number
//! varies from block to block, so the springs cannot be cut by `par_chunks_mut`. Collecting the
//! pieces into a vector at every pass was one of the allocations of a step; this producer cuts
//! them where rayon splits the work, at the list offsets of the blocks' first particles.

use rayon::iter::plumbing::{bridge, Consumer, Producer, ProducerCallback, UnindexedConsumer};
use rayon::prelude::*;

use crate::math::Vec3;

/// The springs of blocks `first..first + blocks` of `block` particles each: block c's are
/// `springs[offsets[c block] − offsets[first block]..offsets[(c + 1) block] − …]`, the row
/// offsets capped at the last particle. Without springs (a frictionless pass) every piece is
/// empty.
pub(super) struct BlockSprings<'s> {
    springs: &'s mut [Vec3],
    /// `NeighborList::offsets` (n + 1 entries), or `None` without springs.
    offsets: Option<&'s [u32]>,
    first: usize,
    blocks: usize,
    /// Particles per block (`NeighborList::block`).
    block: usize,
}

impl<'s> BlockSprings<'s> {
    /// The springs of every block of `block` particles of a list with row offsets `offsets`
    /// (n + 1 entries), or one empty piece per block when `springs` is `None`.
    pub fn new(springs: Option<&'s mut [Vec3]>, offsets: &'s [u32], block: usize) -> Self {
        let blocks = offsets.len().saturating_sub(1).div_ceil(block);
        let (springs, offsets) = match springs {
            Some(s) => (s, Some(offsets)),
            None => (<&mut [Vec3]>::default(), None),
        };
        BlockSprings {
            springs,
            offsets,
            first: 0,
            blocks,
            block,
        }
    }

    /// Index in `springs` at which block `c` (counted from `first`) starts.
    fn start(&self, c: usize) -> usize {
        match self.offsets {
            Some(o) => {
                let last = o.len() - 1;
                let at = |b: usize| o[(b * self.block).min(last)] as usize;
                at(self.first + c) - at(self.first)
            }
            None => 0,
        }
    }

    /// Takes the first block's springs off the front.
    fn take_front(&mut self) -> Option<&'s mut [Vec3]> {
        if self.blocks == 0 {
            return None;
        }
        let len = self.start(1);
        let (head, tail) = std::mem::take(&mut self.springs).split_at_mut(len);
        self.springs = tail;
        self.first += 1;
        self.blocks -= 1;
        Some(head)
    }

    /// Takes the last block's springs off the back.
    fn take_back(&mut self) -> Option<&'s mut [Vec3]> {
        if self.blocks == 0 {
            return None;
        }
        let cut = self.start(self.blocks - 1);
        let (head, tail) = std::mem::take(&mut self.springs).split_at_mut(cut);
        self.springs = head;
        self.blocks -= 1;
        Some(tail)
    }
}

impl<'s> Producer for BlockSprings<'s> {
    type Item = &'s mut [Vec3];
    type IntoIter = Pieces<'s>;

    fn into_iter(self) -> Pieces<'s> {
        Pieces(self)
    }

    fn split_at(self, index: usize) -> (Self, Self) {
        let cut = self.start(index);
        let (head, tail) = self.springs.split_at_mut(cut);
        (
            BlockSprings {
                springs: head,
                offsets: self.offsets,
                first: self.first,
                blocks: index,
                block: self.block,
            },
            BlockSprings {
                springs: tail,
                offsets: self.offsets,
                first: self.first + index,
                blocks: self.blocks - index,
                block: self.block,
            },
        )
    }
}

/// The pieces of a [`BlockSprings`] one after the other, as one task takes them.
pub(super) struct Pieces<'s>(BlockSprings<'s>);

impl<'s> Iterator for Pieces<'s> {
    type Item = &'s mut [Vec3];

    fn next(&mut self) -> Option<Self::Item> {
        self.0.take_front()
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.0.blocks, Some(self.0.blocks))
    }
}

impl DoubleEndedIterator for Pieces<'_> {
    fn next_back(&mut self) -> Option<Self::Item> {
        self.0.take_back()
    }
}

impl ExactSizeIterator for Pieces<'_> {}

impl<'s> ParallelIterator for BlockSprings<'s> {
    type Item = &'s mut [Vec3];

    fn drive_unindexed<C: UnindexedConsumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn opt_len(&self) -> Option<usize> {
        Some(self.blocks)
    }
}

impl IndexedParallelIterator for BlockSprings<'_> {
    fn len(&self) -> usize {
        self.blocks
    }

    fn drive<C: Consumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn with_producer<CB: ProducerCallback<Self::Item>>(self, callback: CB) -> CB::Output {
        callback.callback(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::MIN_BLOCK as BLOCK;

    /// Row offsets of `n` particles with `k % 3` pairs each.
    fn offsets(n: usize) -> Vec<u32> {
        let mut o = vec![0u32];
        for k in 0..n {
            o.push(o[k] + (k % 3) as u32);
        }
        o
    }

    #[test]
    fn each_block_gets_its_rows_springs_whichever_way_it_is_split() {
        let n = 5 * BLOCK + 17;
        let o = offsets(n);
        let mut springs: Vec<Vec3> = (0..o[n]).map(|k| Vec3::repeat(k as f64)).collect();
        let blocks = n.div_ceil(BLOCK);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let pieces: Vec<(usize, usize, usize)> = pool.install(|| {
            BlockSprings::new(Some(&mut springs), &o, BLOCK)
                .with_min_len(1)
                .enumerate()
                .map(|(c, s)| (c, s.len(), s.first().map_or(0, |v| v.x as usize)))
                .collect()
        });
        assert_eq!(pieces.len(), blocks);
        for (c, len, first) in pieces {
            let (lo, hi) = (o[c * BLOCK] as usize, o[((c + 1) * BLOCK).min(n)] as usize);
            assert_eq!(
                (len, first),
                (hi - lo, if hi > lo { lo } else { 0 }),
                "block {c}"
            );
        }
        // Sequentially, from both ends.
        let mut it = Producer::into_iter(BlockSprings::new(Some(&mut springs), &o, BLOCK));
        let last = it.next_back().unwrap();
        assert_eq!(last.len(), (o[n] - o[(blocks - 1) * BLOCK]) as usize);
        assert_eq!(it.len(), blocks - 1);
        assert_eq!(
            it.map(|s| s.len()).sum::<usize>(),
            o[(blocks - 1) * BLOCK] as usize
        );
    }

    #[test]
    fn without_springs_every_piece_is_empty() {
        let o = offsets(3 * BLOCK);
        let pieces = Producer::into_iter(BlockSprings::new(None, &o, BLOCK));
        let pieces: Vec<usize> = pieces.map(|s| s.len()).collect();
        assert_eq!(pieces, vec![0, 0, 0]);
    }
}
