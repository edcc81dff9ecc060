//! Binary erosion and dilation with a 3 × 3 square, OpenCV's `erode`/`dilate` on a 0/1 mask.
//!
//! A 3 × 3 square is separable: a pixel survives erosion when its row-neighbourhood minimum
//! and then the column minimum of those are set (dilation: maximum). Pixels outside the image
//! are neutral (they neither erode nor dilate), as OpenCV's default border value does.

/// Which operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Erode,
    Dilate,
}

#[inline]
fn combine(op: Op, a: u8, b: u8) -> u8 {
    match op {
        Op::Erode => a & b,
        Op::Dilate => a | b,
    }
}

fn pass3x3(op: Op, mask: &mut [u8], tmp: &mut Vec<u8>, width: usize, height: usize) {
    assert_eq!(mask.len(), width * height, "mask is not width x height");
    if width == 0 || height == 0 {
        return;
    }
    tmp.resize(mask.len(), 0);
    // Horizontal: out[x] = m[x-1] op m[x] op m[x+1], neutral outside.
    for (src, dst) in mask.chunks_exact(width).zip(tmp.chunks_exact_mut(width)) {
        if width == 1 {
            dst[0] = src[0];
            continue;
        }
        dst[0] = combine(op, src[0], src[1]);
        dst[width - 1] = combine(op, src[width - 2], src[width - 1]);
        for ((d, (&a, &b)), &c) in
            dst[1..width - 1].iter_mut().zip(src.iter().zip(&src[1..])).zip(&src[2..])
        {
            *d = combine(op, combine(op, a, b), c);
        }
    }
    // Vertical, back into `mask`.
    for y in 0..height {
        let up = if y > 0 { y - 1 } else { y };
        let down = if y + 1 < height { y + 1 } else { y };
        let (a, b, c) = (
            &tmp[up * width..][..width],
            &tmp[y * width..][..width],
            &tmp[down * width..][..width],
        );
        for (((m, &a), &b), &c) in mask[y * width..][..width].iter_mut().zip(a).zip(b).zip(c) {
            *m = combine(op, combine(op, a, b), c);
        }
    }
}

/// Erodes the 0/1 `mask` with a 3 × 3 square `iterations` times (`tmp` is scratch).
pub fn erode3x3(
    mask: &mut [u8],
    tmp: &mut Vec<u8>,
    width: usize,
    height: usize,
    iterations: usize,
) {
    for _ in 0..iterations {
        pass3x3(Op::Erode, mask, tmp, width, height);
    }
}

/// Dilates the 0/1 `mask` with a 3 × 3 square `iterations` times (`tmp` is scratch).
pub fn dilate3x3(
    mask: &mut [u8],
    tmp: &mut Vec<u8>,
    width: usize,
    height: usize,
    iterations: usize,
) {
    for _ in 0..iterations {
        pass3x3(Op::Dilate, mask, tmp, width, height);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct 3 × 3 definition, neutral outside.
    fn reference(op: Op, m: &[u8], w: usize, h: usize) -> Vec<u8> {
        let mut out = vec![0; m.len()];
        for y in 0..h {
            for x in 0..w {
                let mut v = match op {
                    Op::Erode => 1,
                    Op::Dilate => 0,
                };
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let (xx, yy) = (x as i32 + dx, y as i32 + dy);
                        if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                            v = combine(op, v, m[yy as usize * w + xx as usize]);
                        }
                    }
                }
                out[y * w + x] = v;
            }
        }
        out
    }

    #[test]
    fn matches_the_definition_on_random_masks() {
        let mut tmp = Vec::new();
        for (w, h, seed) in [(17usize, 11usize, 1u64), (1, 9, 2), (9, 1, 3), (30, 30, 4)] {
            let mut s = seed;
            let m: Vec<u8> = (0..w * h)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    u8::from((s >> 33) % 3 != 0)
                })
                .collect();
            for op in [Op::Erode, Op::Dilate] {
                let mut got = m.clone();
                pass3x3(op, &mut got, &mut tmp, w, h);
                assert_eq!(got, reference(op, &m, w, h), "{op:?} {w}x{h}");
            }
        }
    }

    #[test]
    fn opening_removes_small_specks_and_keeps_a_square() {
        let (w, h) = (40, 30);
        let mut m = vec![0u8; w * h];
        for y in 5..20 {
            for x in 5..20 {
                m[y * w + x] = 1;
            }
        }
        for (x, y) in [(30, 5), (31, 5), (30, 6), (31, 6), (35, 25)] {
            m[y * w + x] = 1; // 2 x 2 speck and a single pixel
        }
        let before_square: Vec<u8> = m.clone();
        let mut tmp = Vec::new();
        erode3x3(&mut m, &mut tmp, w, h, 2);
        dilate3x3(&mut m, &mut tmp, w, h, 2);
        for y in 0..h {
            for x in 0..w {
                let in_square = (5..20).contains(&x) && (5..20).contains(&y);
                assert_eq!(m[y * w + x], u8::from(in_square), "({x},{y})");
            }
        }
        assert_ne!(before_square, m);
    }
}
