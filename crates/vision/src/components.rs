//! The largest 8-connected component of a 0/1 mask, and its boundary pixels.

/// The largest component found by [`largest_component`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Component {
    /// Number of pixels in the component.
    pub area_px: usize,
    /// Pixels of the component with at least one 4-neighbour outside it (or on the image
    /// edge), as `(x, y)`: the points whose enclosing circle is the component's.
    pub boundary: Vec<(u32, u32)>,
}

/// Reusable buffers for [`largest_component`].
#[derive(Debug, Default, Clone)]
pub struct ComponentScratch {
    visited: Vec<u8>,
    stack: Vec<u32>,
    current: Vec<u32>,
    best: Vec<u32>,
}

/// Finds the largest 8-connected component of the 0/1 `mask` (`width × height`), or `None`
/// when the mask is empty. Ties go to the component found first in row-major order.
pub fn largest_component(
    mask: &[u8],
    width: usize,
    height: usize,
    scratch: &mut ComponentScratch,
) -> Option<Component> {
    assert_eq!(mask.len(), width * height, "mask is not width x height");
    let ComponentScratch { visited, stack, current, best } = scratch;
    visited.clear();
    visited.resize(mask.len(), 0);
    best.clear();
    for start in 0..mask.len() {
        if mask[start] == 0 || visited[start] != 0 {
            continue;
        }
        current.clear();
        stack.clear();
        stack.push(start as u32);
        visited[start] = 1;
        while let Some(i) = stack.pop() {
            current.push(i);
            let (x, y) = ((i as usize) % width, (i as usize) / width);
            let x0 = x.saturating_sub(1);
            let x1 = (x + 1).min(width - 1);
            let y0 = y.saturating_sub(1);
            let y1 = (y + 1).min(height - 1);
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    let j = yy * width + xx;
                    if mask[j] != 0 && visited[j] == 0 {
                        visited[j] = 1;
                        stack.push(j as u32);
                    }
                }
            }
        }
        if current.len() > best.len() {
            std::mem::swap(current, best);
        }
    }
    if best.is_empty() {
        return None;
    }
    let inside = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < height
            && mask[y as usize * width + x as usize] != 0
    };
    let boundary = best
        .iter()
        .map(|&i| ((i as usize % width) as isize, (i as usize / width) as isize))
        .filter(|&(x, y)| {
            !(inside(x - 1, y) && inside(x + 1, y) && inside(x, y - 1) && inside(x, y + 1))
        })
        .map(|(x, y)| (x as u32, y as u32))
        .collect();
    Some(Component { area_px: best.len(), boundary })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_largest_and_joins_diagonals() {
        let (w, h) = (10, 6);
        let mut m = vec![0u8; w * h];
        // a diagonal chain of 4 pixels (8-connected: one component)
        for k in 0..4 {
            m[k * w + k] = 1;
        }
        // a 2 x 2 block
        for (x, y) in [(7, 1), (8, 1), (7, 2), (8, 2)] {
            m[y * w + x] = 1;
        }
        // a line of 3
        for x in 5..8 {
            m[5 * w + x] = 1;
        }
        let c = largest_component(&m, w, h, &mut ComponentScratch::default()).unwrap();
        assert_eq!(c.area_px, 4);
        let mut b = c.boundary.clone();
        b.sort();
        assert_eq!(b, vec![(0, 0), (1, 1), (2, 2), (3, 3)], "first of the tied components");
    }

    #[test]
    fn empty_mask_has_none_and_a_filled_block_has_its_rim_as_boundary() {
        let mut scratch = ComponentScratch::default();
        assert!(largest_component(&[0; 12], 4, 3, &mut scratch).is_none());
        let (w, h) = (8, 8);
        let mut m = vec![0u8; w * h];
        for y in 2..7 {
            for x in 1..6 {
                m[y * w + x] = 1;
            }
        }
        let c = largest_component(&m, w, h, &mut scratch).unwrap();
        assert_eq!(c.area_px, 25);
        assert_eq!(c.boundary.len(), 16, "5 x 5 block: 25 − 9 interior");
    }
}
