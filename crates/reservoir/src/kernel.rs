//! The reservoirs' inner loop: `y ← y + W x` for a module's recurrent matrix W (eq. 2.1),
//! over W stored in row panels, with kernels chosen at run time for the CPU at hand.
//!
//! # Layout
//!
//! W (N × N) is cut into panels of P = [`Lane::PANEL`] consecutive rows, one 64-byte cache
//! line of each column (8 rows of f64, 16 of f32); panel k holds rows `kP .. kP+P` column
//! after column, so `data[k·N·P + j·P + r] = W[kP + r][j]` (rows past N in the last panel are
//! zero). One pass over a panel streams it contiguously while its P partial sums stay in
//! vector registers; every y_i is read and written once per product. A product reads several
//! panels side by side, so the CPU streams several lines at once (measured on the development
//! machine, two 8-row streams of f64 feed the multiply–adds faster than one 16-row stream).
//!
//! # The same bits on every CPU
//!
//! Each y_i is summed in one fixed order, column j ascending, one rounded multiply and one
//! rounded add per term — `y_i ← (…((y_i + W_i0 x_0) + W_i1 x_1) + …) + W_i(N−1) x_(N−1)` —
//! which is the order of the transposed column-axpy product used before (the four-column
//! blocked one of issue 3). The vector kernels only compute several rows' chains side by
//! side; they never reassociate and never fuse the multiply into the add (Rust does not
//! contract `a * b + c`, and no `fma` feature is enabled), so the portable kernel, the AVX2
//! one and the AVX-512 one give identical bits, whatever the CPU (tested).

/// Calls `$avx512(args)` when `$kernel` is [`Kernel::Avx512`] and the CPU has AVX-512F,
/// `$avx2(args)` when it is [`Kernel::Avx2`] and the CPU has AVX2, else `$portable(args)`;
/// the first two are the portable function's body compiled under `#[target_feature]`.
/// Expands to a function's tail (it `return`s the vector kernels' results).
macro_rules! dispatch {
    ($kernel:expr, $avx512:ident, $avx2:ident, $portable:ident, ($($arg:expr),*)) => {{
        let kernel: $crate::kernel::Kernel = $kernel;
        #[cfg(target_arch = "x86_64")]
        {
            if kernel == $crate::kernel::Kernel::Avx512
                && std::arch::is_x86_feature_detected!("avx512f")
            {
                // SAFETY: the CPU has AVX-512F (checked just above), the only requirement of
                // a `target_feature(enable = "avx512f")` function.
                #[allow(unsafe_code)]
                return unsafe { $avx512($($arg),*) };
            }
            if kernel == $crate::kernel::Kernel::Avx2
                && std::arch::is_x86_feature_detected!("avx2")
            {
                // SAFETY: the CPU has AVX2 (checked just above), the only requirement of a
                // `target_feature(enable = "avx2")` function.
                #[allow(unsafe_code)]
                return unsafe { $avx2($($arg),*) };
            }
        }
        let _ = kernel;
        $portable($($arg),*)
    }};
}
pub(crate) use dispatch;

/// Defines the two vector kernels [`dispatch!`] calls: `$avx512` and `$avx2`, each the body
/// of the `#[inline(always)]` function `$portable` compiled under its `#[target_feature]`
/// (LLVM then vectorises it for that instruction set). Only on x86-64.
macro_rules! target_wrappers {
    ($avx512:ident, $avx2:ident => $portable:ident
        $(<$($g:ident: $bound:path),*>)? ($($arg:ident: $ty:ty),*) $(-> $ret:ty)?) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        fn $avx512 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
            $portable($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
            $portable($($arg),*)
        }
    };
}
pub(crate) use target_wrappers;

/// An element type of the kernels: f64 or f32.
pub trait Lane:
    Copy
    + Default
    + PartialEq
    + std::fmt::Debug
    + std::ops::Add<Output = Self>
    + std::ops::Mul<Output = Self>
    + Send
    + Sync
{
    /// Rows per panel: one 64-byte cache line of a column (two AVX2 registers, one AVX-512
    /// one). Only 8 (f64) and 16 (f32).
    const PANEL: usize;
}
impl Lane for f64 {
    const PANEL: usize = 8;
}
impl Lane for f32 {
    const PANEL: usize = 16;
}

/// Which kernel runs the product (see the module docs: all give the same bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Plain Rust, compiled for the build's baseline target (SSE2 on x86-64).
    Portable,
    /// The same code compiled with AVX2 enabled (x86-64 CPUs that have it).
    Avx2,
    /// The same code compiled with AVX-512F enabled (x86-64 CPUs that have it).
    Avx512,
}

impl Kernel {
    /// The kernel products run on: the fastest this CPU runs, or [`Kernel::Portable`] when the
    /// environment variable `PURKINJE_KERNEL` is `portable` (to check on a given CPU that the
    /// vector kernels give the portable bits; read once per process).
    pub fn best() -> Self {
        static CHOSEN: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
        *CHOSEN.get_or_init(|| {
            let portable = std::env::var("PURKINJE_KERNEL").is_ok_and(|v| v == "portable");
            if portable { Self::Portable } else { Self::fastest() }
        })
    }

    /// The fastest kernel this CPU runs.
    pub fn fastest() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// Every kernel this CPU runs, portable first.
    pub fn available() -> Vec<Self> {
        let mut all = vec![Self::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                all.push(Self::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                all.push(Self::Avx512);
            }
        }
        all
    }
}

/// A square matrix in row panels (see the module docs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panels<T> {
    n: usize,
    data: Vec<T>,
}

impl<T: Lane> Panels<T> {
    /// The panels of the row-major `n × n` matrix `w`, each entry mapped by `f` (e.g. the
    /// rescaling by g / ρ, or the rounding to f32).
    pub fn from_rows<S: Copy>(n: usize, w: &[S], f: impl Fn(S) -> T) -> Self {
        assert_eq!(w.len(), n * n, "matrix data does not match its size");
        if n == 0 {
            return Self::default();
        }
        let p = T::PANEL;
        let panels = n.div_ceil(p);
        let mut data = vec![T::default(); panels * n * p];
        for (k, panel) in data.chunks_exact_mut(n * p).enumerate() {
            for r in 0..p.min(n - k * p) {
                let row = &w[(k * p + r) * n..(k * p + r + 1) * n];
                for (j, &v) in row.iter().enumerate() {
                    panel[j * p + r] = f(v);
                }
            }
        }
        Self { n, data }
    }

    /// The same matrix with every entry mapped by `f`.
    pub fn map<U: Lane>(&self, f: impl Fn(T) -> U) -> Panels<U> {
        if U::PANEL == T::PANEL {
            return Panels { n: self.n, data: self.data.iter().map(|&v| f(v)).collect() };
        }
        // Another panel height (f64 → f32): laid out again.
        Panels::from_rows(self.n, &self.to_rows(), f)
    }

    /// Every entry multiplied by `s` in place (the same bits as mapping `|v| v * s` in
    /// [`Panels::from_rows`]).
    pub fn scale(&mut self, s: T) {
        for v in &mut self.data {
            *v = *v * s;
        }
    }

    /// N.
    pub fn size(&self) -> usize {
        self.n
    }

    /// True for the empty (0 × 0) matrix.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The panels' storage, in the layout of the module docs (e.g. for a bandwidth probe
    /// that reads the same bytes as a product).
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// `W[i][j]`.
    pub fn get(&self, i: usize, j: usize) -> T {
        assert!(i < self.n && j < self.n, "({i}, {j}) outside a {0} x {0} matrix", self.n);
        let p = T::PANEL;
        self.data[(i / p) * self.n * p + j * p + i % p]
    }

    /// The matrix back in row-major order.
    pub fn to_rows(&self) -> Vec<T> {
        let n = self.n;
        (0..n * n).map(|k| self.get(k / n, k % n)).collect()
    }

    /// `y ← y + W x` on the fastest kernel (x and y: N values; see the module docs for the
    /// order of the sums).
    pub fn mul_acc(&self, x: &[T], y: &mut [T]) {
        self.mul_acc_with(Kernel::best(), x, y);
    }

    /// [`Panels::mul_acc`] on a given kernel; one this CPU does not run falls back to the
    /// portable one.
    pub fn mul_acc_with(&self, kernel: Kernel, x: &[T], y: &mut [T]) {
        let n = self.n;
        let (x, y) = (&x[..n], &mut y[..n]);
        dispatch!(kernel, mul_acc_avx512, mul_acc_avx2, mul_acc_portable, (n, &self.data, x, y))
    }
}

target_wrappers!(mul_acc_avx512, mul_acc_avx2 => mul_acc_portable
    <T: Lane>(n: usize, data: &[T], x: &[T], y: &mut [T]));

/// The kernel itself; inlined into each `target_feature` wrapper, which LLVM then vectorises
/// for that feature set. Panels go several at a time (f64: three, six AVX2 registers of
/// partial sums; f32: four, eight registers; the fastest measured on the development
/// machine), so that enough independent chains of adds are in flight to hide the add's
/// latency (one panel's two registers are not: each waits on its own previous add) and
/// several lines stream at once; the last, partial panel only computes its rows rounded up
/// to four. Neither changes any sum's order.
#[inline(always)]
fn mul_acc_portable<T: Lane>(n: usize, data: &[T], x: &[T], y: &mut [T]) {
    match T::PANEL {
        8 => grouped::<T, 8, 3>(n, data, x, y),
        _ => grouped::<T, 16, 4>(n, data, x, y),
    }
}

/// The product `G` panels at a time; the panels left over one at a time, the last one (or the
/// last group) together with the partial panel.
#[inline(always)]
fn grouped<T: Lane, const P: usize, const G: usize>(n: usize, data: &[T], x: &[T], y: &mut [T]) {
    let full = n / P;
    let (groups, lone) = (full / G, full % G);
    let rest = n - full * P;
    for g in 0..groups {
        if g + 1 == groups && lone == 0 {
            with_tail::<T, P, G>(rest, n, data, g * G, x, y);
        } else {
            block_acc::<T, P, G, 0>(n, data, g * G, x, y);
        }
    }
    for p in groups * G..full {
        if p + 1 == full {
            with_tail::<T, P, 1>(rest, n, data, p, x, y);
        } else {
            block_acc::<T, P, 1, 0>(n, data, p, x, y);
        }
    }
    if full == 0 {
        with_tail::<T, P, 0>(rest, n, data, 0, x, y);
    }
}

/// [`block_acc`] of `G` panels from `first` on and the `rest` rows of the partial panel after
/// them (rounded up to four).
#[inline(always)]
fn with_tail<T: Lane, const P: usize, const G: usize>(
    rest: usize,
    n: usize,
    data: &[T],
    first: usize,
    x: &[T],
    y: &mut [T],
) {
    // rest < P ≤ 16
    match rest.div_ceil(4) * 4 {
        0 => block_acc::<T, P, G, 0>(n, data, first, x, y),
        4 => block_acc::<T, P, G, 4>(n, data, first, x, y),
        8 => block_acc::<T, P, G, 8>(n, data, first, x, y),
        12 => block_acc::<T, P, G, 12>(n, data, first, x, y),
        _ => block_acc::<T, P, G, 16>(n, data, first, x, y),
    }
}

/// `y ← y + W x` on the rows of `G` full panels from panel `first` on and, when `R > 0`, on
/// the first `R` rows of the next panel (those past N are not written). Each row's sum runs
/// over j ascending, one multiply and one add per term.
#[inline(always)]
fn block_acc<T: Lane, const P: usize, const G: usize, const R: usize>(
    n: usize,
    data: &[T],
    first: usize,
    x: &[T],
    y: &mut [T],
) {
    let stride = n * P;
    let panel = |p: usize| &data[p * stride..(p + 1) * stride];
    let panels: [&[T]; G] = std::array::from_fn(|g| panel(first + g));
    let tail = if R > 0 { panel(first + G) } else { &data[..0] };
    let row0 = first * P;
    let mut acc = [[T::default(); P]; G];
    for (g, a) in acc.iter_mut().enumerate() {
        a.copy_from_slice(&y[row0 + g * P..row0 + (g + 1) * P]);
    }
    let tail_row = row0 + G * P;
    let tail_rows = R.min(n.saturating_sub(tail_row));
    let mut tacc = [T::default(); R];
    tacc[..tail_rows].copy_from_slice(&y[tail_row..tail_row + tail_rows]);
    for (j, &xj) in x[..n].iter().enumerate() {
        for (a, p) in acc.iter_mut().zip(&panels) {
            let col: &[T; P] = p[j * P..(j + 1) * P].try_into().expect("a panel column");
            for (s, &w) in a.iter_mut().zip(col) {
                *s = *s + w * xj;
            }
        }
        if R > 0 {
            let col: &[T; R] = tail[j * P..j * P + R].try_into().expect("a panel column");
            for (s, &w) in tacc.iter_mut().zip(col) {
                *s = *s + w * xj;
            }
        }
    }
    for (g, a) in acc.iter().enumerate() {
        y[row0 + g * P..row0 + (g + 1) * P].copy_from_slice(a);
    }
    y[tail_row..tail_row + tail_rows].copy_from_slice(&tacc[..tail_rows]);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The column-axpy product with W transposed, four columns at a time, as issue 3 wrote it:
    /// the order of sums the panels must reproduce bit for bit.
    fn reference(n: usize, w: &[f64], x: &[f64], y: &mut [f64]) {
        let mut w_t = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                w_t[j * n + i] = w[i * n + j];
            }
        }
        let quads = n / 4;
        for q in 0..quads {
            let j = 4 * q;
            let (c0, c1) = (&w_t[j * n..(j + 1) * n], &w_t[(j + 1) * n..(j + 2) * n]);
            let (c2, c3) = (&w_t[(j + 2) * n..(j + 3) * n], &w_t[(j + 3) * n..(j + 4) * n]);
            for i in 0..n {
                y[i] = y[i] + c0[i] * x[j] + c1[i] * x[j + 1] + c2[i] * x[j + 2] + c3[i] * x[j + 3];
            }
        }
        for j in 4 * quads..n {
            for i in 0..n {
                y[i] += w_t[j * n + i] * x[j];
            }
        }
    }

    fn draw(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        use rand::RngExt as _;
        let mut rng = purkinje_core::seed::rng(seed);
        let mut v = |k: usize| (0..k).map(|_| rng.random::<f64>() - 0.5).collect::<Vec<_>>();
        (v(n * n), v(n), v(n))
    }

    #[test]
    fn every_kernel_gives_the_bits_of_the_column_axpy_product() {
        // Every size up to 70 (each count of panels left over from a group, each width of the
        // partial panel), then larger ones.
        let sizes = (1..=70).chain([100, 129, 257, 1000]);
        for (n, seed) in sizes.zip(1..) {
            let (w, x, y0) = draw(n, seed);
            let mut want = y0.clone();
            reference(n, &w, &x, &mut want);
            let p = Panels::from_rows(n, &w, |v| v);
            for kernel in Kernel::available() {
                let mut y = y0.clone();
                p.mul_acc_with(kernel, &x, &mut y);
                let same = y.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "n = {n}, {kernel:?}");
            }
            // f32: every kernel agrees with the portable one
            let p32 = p.map(|v| v as f32);
            let x32: Vec<f32> = x.iter().map(|&v| v as f32).collect();
            let mut base: Vec<f32> = y0.iter().map(|&v| v as f32).collect();
            let start = base.clone();
            p32.mul_acc_with(Kernel::Portable, &x32, &mut base);
            for kernel in Kernel::available() {
                let mut y = start.clone();
                p32.mul_acc_with(kernel, &x32, &mut y);
                assert_eq!(y, base, "f32, n = {n}, {kernel:?}");
            }
        }
    }

    #[test]
    fn layout_round_trips() {
        let (w, _, _) = draw(19, 9);
        let p = Panels::from_rows(19, &w, |v| v * 2.0);
        assert_eq!(p.size(), 19);
        assert_eq!(p.get(17, 3), w[17 * 19 + 3] * 2.0);
        assert_eq!(p.to_rows(), w.iter().map(|v| v * 2.0).collect::<Vec<_>>());
        // f32 panels are taller than f64 ones: mapping lays the matrix out again
        let p32 = p.map(|v| v as f32);
        assert_eq!(p32.get(17, 3), (w[17 * 19 + 3] * 2.0) as f32);
        assert_eq!(p32.to_rows(), w.iter().map(|v| (v * 2.0) as f32).collect::<Vec<_>>());
        assert_eq!(p32, Panels::from_rows(19, &w, |v| (v * 2.0) as f32));
        let empty = Panels::<f64>::from_rows(0, &[], |v: f64| v);
        assert!(empty.is_empty());
        let mut y: Vec<f64> = Vec::new();
        empty.mul_acc(&[], &mut y);
    }
}
