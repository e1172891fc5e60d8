//! The network of the curve learner: input `t`, one tanh hidden layer of `H` units, three linear
//! outputs — Netlab's `mlp(1, H, 3, 'linear')` — with its error, gradient, Gauss–Newton matrix
//! and exact data Hessian, all computed from the layer structure in `O(N·H²)`.
//!
//! Weights are packed as `[w1 (H), b1 (H), w2 (3 × H, output-major), b2 (3)]`, `W = 5H + 3`.
//! `E_D = ½ Σ_n Σ_k (y_k(t_n) − x_nk)²` and `E_W = ½ Σ w²` over all weights and biases.

use nalgebra::{DMatrix, DVector, Vector3};

/// `tanh` through one `exp` (absolute error below 2e-16, several times faster than libm's).
fn tanh(x: f64) -> f64 {
    let e = (-2.0 * x.abs()).exp();
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

/// Number of outputs (x, y, z).
pub const NOUT: usize = 3;

/// Hidden units whose activations a forward pass keeps on the stack.
const STACK_HIDDEN: usize = 64;

/// A 1-H-3 tanh network.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    /// Hidden units.
    pub hidden: usize,
    /// Packed weights.
    pub w: DVector<f64>,
}

/// The feature matrix `F` of [`Mlp::normal_equations_in`] and its transpose, kept between calls.
/// Each is a few hundred kB, above the allocator's threshold for mapping fresh pages, so building
/// them anew at every Levenberg–Marquardt step cost a third of the learner's time in page faults
/// and zeroing.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    f: DMatrix<f64>,
    ft: DMatrix<f64>,
    /// Hidden activations of every point (row-major, `N × H`) at the parameters `zt` for the
    /// weights `zw`, from the last [`Mlp::data_error_in`]: a Levenberg–Marquardt step that is
    /// accepted builds its normal equations at the weights whose error it has just computed.
    z: Vec<f64>,
    zt: Vec<f64>,
    zw: Option<DVector<f64>>,
}

/// `E_D`, `Jᵀr` and `JᵀJ` over a data set.
pub struct NormalEquations {
    /// `E_D`.
    pub ed: f64,
    /// `∇E_D = Jᵀr`.
    pub grad: DVector<f64>,
    /// `JᵀJ`, the Gauss–Newton part of the data Hessian.
    pub jtj: DMatrix<f64>,
}

impl Mlp {
    /// Number of weights for `h` hidden units.
    pub fn weight_count(h: usize) -> usize {
        5 * h + NOUT
    }

    /// A network with the given weights.
    pub fn new(hidden: usize, w: DVector<f64>) -> Self {
        assert_eq!(w.len(), Self::weight_count(hidden), "weight vector length");
        Self { hidden, w }
    }

    fn w1(&self, h: usize) -> f64 {
        self.w[h]
    }
    fn w2(&self, k: usize, h: usize) -> f64 {
        self.w[2 * self.hidden + k * self.hidden + h]
    }
    fn b2(&self, k: usize) -> f64 {
        self.w[5 * self.hidden + k]
    }

    /// Hidden activations `z_h = tanh(w1_h·t + b1_h)`.
    fn hidden_at(&self, t: f64, z: &mut [f64]) {
        let w = self.w.as_slice();
        let (w1, b1) = (&w[..self.hidden], &w[self.hidden..2 * self.hidden]);
        for ((zh, w1h), b1h) in z.iter_mut().zip(w1).zip(b1) {
            *zh = tanh(w1h * t + b1h);
        }
    }

    /// Runs `f` on the hidden activations at `t`, on the stack for up to [`STACK_HIDDEN`]
    /// units (the learner's forward passes run hundreds of thousands of times).
    fn with_hidden<R>(&self, t: f64, f: impl FnOnce(&[f64]) -> R) -> R {
        if self.hidden <= STACK_HIDDEN {
            let mut z = [0.0; STACK_HIDDEN];
            self.hidden_at(t, &mut z[..self.hidden]);
            f(&z[..self.hidden])
        } else {
            let mut z = vec![0.0; self.hidden];
            self.hidden_at(t, &mut z);
            f(&z)
        }
    }

    /// The output `y(t)`.
    pub fn forward(&self, t: f64) -> Vector3<f64> {
        self.with_hidden(t, |z| self.output_from(z))
    }

    /// The output for the hidden activations `z`.
    fn output_from(&self, z: &[f64]) -> Vector3<f64> {
        let hn = self.hidden;
        let w2 = &self.w.as_slice()[2 * hn..5 * hn];
        Vector3::from_fn(|k, _| {
            self.b2(k)
                + w2[k * hn..(k + 1) * hn]
                    .iter()
                    .zip(z)
                    .map(|(w, zh)| w * zh)
                    .sum::<f64>()
        })
    }

    /// `dy/dt`.
    pub fn derivative(&self, t: f64) -> Vector3<f64> {
        self.with_hidden(t, |z| self.derivative_from(z))
    }

    fn derivative_from(&self, z: &[f64]) -> Vector3<f64> {
        Vector3::from_fn(|k, _| {
            (0..self.hidden)
                .map(|h| self.w2(k, h) * (1.0 - z[h] * z[h]) * self.w1(h))
                .sum::<f64>()
        })
    }

    /// `∂y_k/∂w` at `t` for each output: a `3 × W` matrix.
    pub fn output_gradients(&self, t: f64) -> DMatrix<f64> {
        let hn = self.hidden;
        let mut z = vec![0.0; hn];
        self.hidden_at(t, &mut z);
        let mut g = DMatrix::zeros(NOUT, Self::weight_count(hn));
        for k in 0..NOUT {
            for h in 0..hn {
                let s = 1.0 - z[h] * z[h];
                g[(k, h)] = self.w2(k, h) * s * t;
                g[(k, hn + h)] = self.w2(k, h) * s;
                g[(k, 2 * hn + k * hn + h)] = z[h];
            }
            g[(k, 5 * hn + k)] = 1.0;
        }
        g
    }

    /// `E_D` over `(t_n, x_n)`.
    pub fn data_error(&self, t: &[f64], x: &[Vector3<f64>]) -> f64 {
        self.data_error_in(t, x, &mut Scratch::default())
    }

    /// [`Mlp::data_error`], keeping the hidden activations in `scratch` for
    /// the normal equations at these weights.
    pub fn data_error_in(&self, t: &[f64], x: &[Vector3<f64>], scratch: &mut Scratch) -> f64 {
        let hn = self.hidden;
        let n = t.len().min(x.len());
        scratch.z.resize(n * hn, 0.0);
        let mut ed = 0.0;
        for ((&tn, xn), z) in t.iter().zip(x).zip(scratch.z.chunks_exact_mut(hn.max(1))) {
            self.hidden_at(tn, &mut z[..hn]);
            ed += 0.5 * (self.output_from(&z[..hn]) - xn).norm_squared();
        }
        scratch.zt.clear();
        scratch.zt.extend_from_slice(&t[..n]);
        scratch.zw = Some(self.w.clone());
        ed
    }

    /// `E_W = ½ Σ w²`.
    pub fn weight_error(&self) -> f64 {
        0.5 * self.w.norm_squared()
    }

    /// `E_D`, `Jᵀr` and `JᵀJ`, from the layer structure (see the module docs for the layout).
    ///
    /// Every block of `JᵀJ` is a sum over the points of products of three per-point features:
    /// `s_h·t`, `s_h` (with `s = 1 − z²`) and `[z, 1]`. They are the columns of one `N × (3H+1)`
    /// matrix `F`, so all the sums are the one product `FᵀF`, and `Jᵀr` comes from `FᵀR` with the
    /// residuals `R` (`N × 3`). Both are matrix products, which nalgebra hands to a SIMD kernel.
    pub fn normal_equations(&self, t: &[f64], x: &[Vector3<f64>]) -> NormalEquations {
        self.normal_equations_in(t, x, &mut Scratch::default())
    }

    /// [`Mlp::normal_equations`] with `F` built in `scratch` (the same numbers).
    pub fn normal_equations_in(
        &self,
        t: &[f64],
        x: &[Vector3<f64>],
        scratch: &mut Scratch,
    ) -> NormalEquations {
        let hn = self.hidden;
        let nw = Self::weight_count(hn);
        let n = t.len().min(x.len());
        let (cut, cs, cv) = (0, hn, 2 * hn); // column offsets of s·t, s and [z, 1] in F
        let kf = 3 * hn + 1;
        // Every entry of F is written below.
        if scratch.f.shape() != (n, kf) {
            scratch.f = DMatrix::zeros(n, kf);
            scratch.ft = DMatrix::zeros(kf, n);
        }
        let cached = scratch.zw.as_ref() == Some(&self.w) && scratch.zt[..] == t[..n];
        let f = &mut scratch.f;
        let mut z = vec![0.0; hn];
        for (row, &tn) in t.iter().take(n).enumerate() {
            if cached {
                z.copy_from_slice(&scratch.z[row * hn..(row + 1) * hn]);
            } else {
                self.hidden_at(tn, &mut z);
            }
            for (h, &zh) in z.iter().enumerate() {
                let sh = 1.0 - zh * zh;
                f[(row, cut + h)] = sh * tn;
                f[(row, cs + h)] = sh;
                f[(row, cv + h)] = zh;
            }
            f[(row, cv + hn)] = 1.0;
        }
        // Output weights with the bias as the last row: y = [z, 1] · W.
        let wout = DMatrix::from_fn(hn + 1, NOUT, |h, k| {
            if h < hn { self.w2(k, h) } else { self.b2(k) }
        });
        let mut r = f.columns(cv, hn + 1) * &wout;
        for (row, xn) in x.iter().take(n).enumerate() {
            for k in 0..NOUT {
                r[(row, k)] -= xn[k];
            }
        }
        let ed = 0.5 * r.norm_squared();
        f.transpose_to(&mut scratch.ft);
        let g = &scratch.ft * &*f;
        let p = &scratch.ft * &r;
        let mut grad = DVector::<f64>::zeros(nw);
        for h in 0..hn {
            for k in 0..NOUT {
                let w = self.w2(k, h);
                grad[h] += w * p[(cut + h, k)];
                grad[hn + h] += w * p[(cs + h, k)];
                grad[2 * hn + k * hn + h] = p[(cv + h, k)];
            }
        }
        for k in 0..NOUT {
            grad[5 * hn + k] = p[(cv + hn, k)];
        }
        // C_hh' = Σ_k w2_kh w2_kh' is the same for every point.
        let c = DMatrix::from_fn(hn, hn, |a, b| {
            (0..NOUT)
                .map(|k| self.w2(k, a) * self.w2(k, b))
                .sum::<f64>()
        });
        let mut jtj = DMatrix::<f64>::zeros(nw, nw);
        for a in 0..hn {
            for b in 0..hn {
                let cab = c[(a, b)];
                jtj[(a, b)] = cab * g[(cut + a, cut + b)];
                jtj[(a, hn + b)] = cab * g[(cut + a, cs + b)];
                jtj[(hn + a, b)] = cab * g[(cs + a, cut + b)];
                jtj[(hn + a, hn + b)] = cab * g[(cs + a, cs + b)];
            }
        }
        for k in 0..NOUT {
            let out = |h: usize| {
                if h < hn {
                    2 * hn + k * hn + h
                } else {
                    5 * hn + k
                }
            };
            for a in 0..=hn {
                for b in 0..=hn {
                    jtj[(out(a), out(b))] = g[(cv + a, cv + b)];
                }
            }
            for a in 0..hn {
                let w = self.w2(k, a);
                for b in 0..=hn {
                    let (i1, i0, o) = (a, hn + a, out(b));
                    let (q1, q0) = (g[(cut + a, cv + b)], g[(cs + a, cv + b)]);
                    jtj[(i1, o)] = w * q1;
                    jtj[(o, i1)] = w * q1;
                    jtj[(i0, o)] = w * q0;
                    jtj[(o, i0)] = w * q0;
                }
            }
        }
        NormalEquations { ed, grad, jtj }
    }

    /// The exact Hessian of `E_D`: `JᵀJ + Σ_n Σ_k r_nk ∇²y_k(t_n)`.
    pub fn data_hessian(&self, t: &[f64], x: &[Vector3<f64>]) -> DMatrix<f64> {
        self.data_hessian_in(t, x, &mut Scratch::default())
    }

    /// [`Mlp::data_hessian`] with `F` built in `scratch` (the same numbers).
    pub fn data_hessian_in(
        &self,
        t: &[f64],
        x: &[Vector3<f64>],
        scratch: &mut Scratch,
    ) -> DMatrix<f64> {
        let hn = self.hidden;
        let mut hess = self.normal_equations_in(t, x, scratch).jtj;
        let mut z = vec![0.0; hn];
        for (&tn, xn) in t.iter().zip(x) {
            self.hidden_at(tn, &mut z);
            let y = Vector3::from_fn(|k, _| {
                self.b2(k) + (0..hn).map(|h| self.w2(k, h) * z[h]).sum::<f64>()
            });
            let r = y - xn;
            for h in 0..hn {
                let s = 1.0 - z[h] * z[h];
                let ds = -2.0 * z[h] * s; // d(1 − z²)/da
                let rw: f64 = (0..NOUT).map(|k| r[k] * self.w2(k, h)).sum();
                hess[(h, h)] += rw * ds * tn * tn;
                hess[(h, hn + h)] += rw * ds * tn;
                hess[(hn + h, h)] += rw * ds * tn;
                hess[(hn + h, hn + h)] += rw * ds;
                for k in 0..NOUT {
                    let o = 2 * hn + k * hn + h;
                    hess[(h, o)] += r[k] * s * tn;
                    hess[(o, h)] += r[k] * s * tn;
                    hess[(hn + h, o)] += r[k] * s;
                    hess[(o, hn + h)] += r[k] * s;
                }
            }
        }
        hess
    }
}
