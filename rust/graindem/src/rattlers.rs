//! Rattlers: the particles a contact network cannot hold (thesis §5.2).
//!
//! A frictionless sphere needs at least d + 1 = 4 contacts to be held in three dimensions, a
//! frictional one at least 2. Particles below that count are removed together with their
//! contacts, repeatedly, since a removal lowers the count of the neighbours. What is left is
//! the largest set in which every particle keeps at least `z_min` contacts (the `z_min`-core of
//! the contact graph), which does not depend on the order of the removals.

/// Marks the rattlers of `n` particles joined by the contacts `pairs` (indices below `n`):
/// `true` for a particle removed when those with fewer than `z_min` contacts are removed
/// recursively. O(n + contacts).
pub fn rattlers(n: usize, pairs: &[(u32, u32)], z_min: usize) -> Vec<bool> {
    let mut count = vec![0usize; n];
    for &(i, j) in pairs {
        count[i as usize] += 1;
        count[j as usize] += 1;
    }
    // The neighbours of p are `partner[start[p]..start[p + 1]]` (compressed rows).
    let mut start = vec![0usize; n + 1];
    for p in 0..n {
        start[p + 1] = start[p] + count[p];
    }
    let mut fill = start[..n].to_vec();
    let mut partner = vec![0u32; start[n]];
    for &(i, j) in pairs {
        partner[fill[i as usize]] = j;
        fill[i as usize] += 1;
        partner[fill[j as usize]] = i;
        fill[j as usize] += 1;
    }
    let mut removed = vec![false; n];
    let mut queue: Vec<usize> = (0..n).filter(|&p| count[p] < z_min).collect();
    while let Some(p) = queue.pop() {
        if removed[p] {
            continue;
        }
        removed[p] = true;
        for &q in &partner[start[p]..start[p + 1]] {
            let q = q as usize;
            if !removed[q] {
                count[q] -= 1;
                if count[q] < z_min {
                    queue.push(q);
                }
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rattlers_are_removed_recursively() {
        // A complete graph on 0..5 (4 contacts each); particle 5 touches 0, 1, 2 and 6 (four
        // contacts), particle 6 touches 5 alone, 7 nothing. 6 and 7 go first, which leaves 5
        // with three contacts: it goes too, and 0..5 keep their four.
        let mut c = Vec::new();
        for a in 0..5 {
            for b in (a + 1)..5 {
                c.push((a, b));
            }
        }
        for a in 0..3 {
            c.push((a, 5));
        }
        c.push((5, 6));
        let r = rattlers(8, &c, 4);
        assert_eq!(r, [false, false, false, false, false, true, true, true]);
    }

    #[test]
    fn a_frictional_chain_is_eaten_from_its_ends() {
        // A ring 0-1-2-3-0 with a tail 3-4-5: with z_min = 2 the tail goes (5, then 4), the
        // ring stays; with z_min = 3 everything goes.
        let c = [(0, 1), (1, 2), (2, 3), (3, 0), (3, 4), (4, 5)];
        assert_eq!(rattlers(6, &c, 2), [false, false, false, false, true, true]);
        assert_eq!(rattlers(6, &c, 3), [true; 6]);
        assert_eq!(rattlers(3, &[], 0), [false; 3]);
    }
}
