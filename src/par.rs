//! Serial/parallel switch for the force loops. Each loop writes one slot per item (element,
//! pair) and the slots are gathered per node or particle in a fixed order afterwards, so the
//! parallel result equals the serial one bit for bit (tests/parallel.rs pins it).

/// Runs `f` over `items` mutably, in parallel when `parallel` is set.
pub fn for_each_mut<T: Send, F>(parallel: bool, items: &mut [T], f: F)
where
    F: Fn(usize, &mut T) + Sync + Send,
{
    if parallel && items.len() > 256 {
        use rayon::prelude::*;
        items
            .par_iter_mut()
            .with_min_len(64)
            .enumerate()
            .for_each(|(i, t)| f(i, t));
    } else {
        for (i, t) in items.iter_mut().enumerate() {
            f(i, t);
        }
    }
}

/// Runs `f` over two equally long slices mutably, item by item (in parallel when `parallel`
/// is set), without collecting pairs.
pub fn for_each_zip_mut<A: Send, B: Send, F>(parallel: bool, a: &mut [A], b: &mut [B], f: F)
where
    F: Fn(usize, &mut A, &mut B) + Sync + Send,
{
    debug_assert_eq!(a.len(), b.len());
    if parallel && a.len() > 256 {
        use rayon::prelude::*;
        a.par_iter_mut()
            .zip(b.par_iter_mut())
            .with_min_len(64)
            .enumerate()
            .for_each(|(i, (x, y))| f(i, x, y));
    } else {
        for (i, (x, y)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
            f(i, x, y);
        }
    }
}

/// A compressed row list: for each row (node, particle) the slots that contribute to it, in
/// increasing slot order.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Gather {
    /// Row start offsets, length rows + 1.
    pub start: Vec<u32>,
    /// Slot indices (contributions), grouped by row.
    pub slot: Vec<u32>,
}

impl Gather {
    /// Builds the gather from `(row, slot)` pairs; rows are `0..rows`.
    pub fn build(rows: usize, pairs: impl Iterator<Item = (usize, usize)> + Clone) -> Self {
        let mut count = vec![0u32; rows + 1];
        for (r, _) in pairs.clone() {
            count[r + 1] += 1;
        }
        for r in 0..rows {
            count[r + 1] += count[r];
        }
        let mut fill = count.clone();
        let mut slot = vec![0u32; count[rows] as usize];
        for (r, s) in pairs {
            slot[fill[r] as usize] = s as u32;
            fill[r] += 1;
        }
        // Slots were pushed in iteration order; sort each row so the order is canonical.
        for r in 0..rows {
            slot[count[r] as usize..count[r + 1] as usize].sort_unstable();
        }
        Gather { start: count, slot }
    }

    /// The slots of row `r`.
    #[inline]
    pub fn row(&self, r: usize) -> &[u32] {
        &self.slot[self.start[r] as usize..self.start[r + 1] as usize]
    }
}
