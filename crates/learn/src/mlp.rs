//! The Q-networks' maths on nalgebra: dense layers, a two-hidden-layer ReLU MLP with an
//! optional dueling head (Q = V + A − mean A), its gradient by backpropagation, and Adam.
//!
//! A batch is a matrix with one column a sample (inputs × n); Q-values come out as
//! actions × n.

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// y = W x + b, with W of outputs × inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub w: DMatrix<f32>,
    pub b: DVector<f32>,
}

impl Dense {
    /// Kaiming-normal weights for a ReLU network (std √(2 / inputs)), biases uniform in
    /// ±1/√inputs.
    pub fn init(inputs: usize, outputs: usize, rng: &mut impl Rng) -> Dense {
        let std = (2.0 / inputs as f64).sqrt();
        let bound = 1.0 / (inputs as f64).sqrt();
        let w = DMatrix::from_fn(outputs, inputs, |_, _| {
            let z: f64 = StandardNormal.sample(rng);
            (std * z) as f32
        });
        let b = DVector::from_fn(outputs, |_, _| rng.random_range(-bound..bound) as f32);
        Dense { w, b }
    }

    fn forward(&self, x: &DMatrix<f32>) -> DMatrix<f32> {
        let mut y = &self.w * x;
        for mut col in y.column_iter_mut() {
            col += &self.b;
        }
        y
    }

    fn zeros_like(&self) -> Dense {
        Dense { w: DMatrix::zeros(self.w.nrows(), self.w.ncols()), b: DVector::zeros(self.b.len()) }
    }

    /// The gradient of a layer whose output gradient is `dy` and input `x`.
    fn grad(x: &DMatrix<f32>, dy: &DMatrix<f32>) -> Dense {
        Dense { w: dy * x.transpose(), b: DVector::from_iterator(dy.nrows(), dy.row_iter().map(|r| r.sum())) }
    }

    fn params_mut(&mut self) -> [&mut [f32]; 2] {
        [self.w.as_mut_slice(), self.b.as_mut_slice()]
    }

    fn params(&self) -> [&[f32]; 2] {
        [self.w.as_slice(), self.b.as_slice()]
    }
}

fn relu(mut m: DMatrix<f32>) -> DMatrix<f32> {
    m.apply(|v| *v = v.max(0.0));
    m
}

/// Inputs → hidden → hidden → actions, ReLU between; dueling adds a value head beside the
/// advantage head `out`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub l1: Dense,
    pub l2: Dense,
    pub out: Dense,
    pub value: Option<Dense>,
}

/// What the forward pass keeps for the backward one: the input and both hidden layers'
/// activations.
pub struct Trace {
    x: DMatrix<f32>,
    h1: DMatrix<f32>,
    h2: DMatrix<f32>,
}

impl Mlp {
    pub fn init(inputs: usize, hidden: usize, actions: usize, dueling: bool, rng: &mut impl Rng) -> Mlp {
        let l1 = Dense::init(inputs, hidden, rng);
        let l2 = Dense::init(hidden, hidden, rng);
        let out = Dense::init(hidden, actions, rng);
        let value = dueling.then(|| Dense::init(hidden, 1, rng));
        Mlp { l1, l2, out, value }
    }

    /// The Q-values of a batch (inputs × n → actions × n).
    pub fn forward(&self, x: &DMatrix<f32>) -> DMatrix<f32> {
        self.layers_forward(x).2
    }

    /// The Q-values, with what the backward pass needs (the input is copied into it).
    pub fn forward_traced(&self, x: &DMatrix<f32>) -> (DMatrix<f32>, Trace) {
        let (h1, h2, q) = self.layers_forward(x);
        (q, Trace { x: x.clone(), h1, h2 })
    }

    /// Both hidden layers' activations and the Q-values.
    fn layers_forward(&self, x: &DMatrix<f32>) -> (DMatrix<f32>, DMatrix<f32>, DMatrix<f32>) {
        let h1 = relu(self.l1.forward(x));
        let h2 = relu(self.l2.forward(&h1));
        let mut q = self.out.forward(&h2);
        if let Some(value) = &self.value {
            let v = value.forward(&h2);
            for (j, mut col) in q.column_iter_mut().enumerate() {
                let shift = v[(0, j)] - col.mean();
                col.add_scalar_mut(shift);
            }
        }
        (h1, h2, q)
    }

    /// The gradient of a loss with respect to every weight, given its gradient `dq` with
    /// respect to the Q-values of the traced batch.
    pub fn backward(&self, t: &Trace, dq: &DMatrix<f32>) -> Mlp {
        let (da, value) = match &self.value {
            None => (dq.clone(), None),
            Some(v) => {
                // q_i = a_i − mean(a) + v: ∂/∂a_j = δ_ij − 1/A, ∂/∂v = 1.
                let mut da = dq.clone();
                for mut col in da.column_iter_mut() {
                    let mean = col.mean();
                    col.add_scalar_mut(-mean);
                }
                let dv = DMatrix::from_iterator(1, dq.ncols(), dq.column_iter().map(|c| c.sum()));
                let dh2_v = v.w.transpose() * &dv;
                (da, Some((Dense::grad(&t.h2, &dv), dh2_v)))
            }
        };
        let out = Dense::grad(&t.h2, &da);
        let mut dh2 = self.out.w.transpose() * &da;
        if let Some((_, dh2_v)) = &value {
            dh2 += dh2_v;
        }
        dh2.zip_apply(&t.h2, |g, h| *g = if h > 0.0 { *g } else { 0.0 });
        let l2 = Dense::grad(&t.h1, &dh2);
        let mut dh1 = self.l2.w.transpose() * &dh2;
        dh1.zip_apply(&t.h1, |g, h| *g = if h > 0.0 { *g } else { 0.0 });
        let l1 = Dense::grad(&t.x, &dh1);
        Mlp { l1, l2, out, value: value.map(|(g, _)| g) }
    }

    /// The layers in a fixed order, with their names in a weights file.
    pub fn layers(&self) -> Vec<(&'static str, &Dense)> {
        let mut v = vec![("l1", &self.l1), ("l2", &self.l2), ("out", &self.out)];
        if let Some(value) = &self.value {
            v.push(("value", value));
        }
        v
    }

    pub fn layers_mut(&mut self) -> Vec<(&'static str, &mut Dense)> {
        let mut v = vec![("l1", &mut self.l1), ("l2", &mut self.l2), ("out", &mut self.out)];
        if let Some(value) = &mut self.value {
            v.push(("value", value));
        }
        v
    }

    fn zeros_like(&self) -> Mlp {
        Mlp {
            l1: self.l1.zeros_like(),
            l2: self.l2.zeros_like(),
            out: self.out.zeros_like(),
            value: self.value.as_ref().map(Dense::zeros_like),
        }
    }
}

/// Adam (β 0.9 / 0.999, ε 1e-8, no weight decay), one moment pair per trainable network.
pub struct Adam {
    pub lr: f64,
    step: i32,
    moments: Vec<(Mlp, Mlp)>,
}

impl Adam {
    pub fn new(lr: f64) -> Adam {
        Adam { lr, step: 0, moments: Vec::new() }
    }

    /// One update of `nets` by their `grads` (in the same order every call).
    pub fn step(&mut self, nets: &mut [&mut Mlp], grads: &[Mlp]) {
        const B1: f64 = 0.9;
        const B2: f64 = 0.999;
        const EPS: f64 = 1e-8;
        if self.moments.is_empty() {
            self.moments = grads.iter().map(|g| (g.zeros_like(), g.zeros_like())).collect();
        }
        self.step += 1;
        let (c1, c2) = (1.0 - B1.powi(self.step), 1.0 - B2.powi(self.step));
        for ((net, grad), (m, v)) in nets.iter_mut().zip(grads).zip(self.moments.iter_mut()) {
            let layers = net.layers_mut().into_iter().zip(grad.layers()).zip(m.layers_mut().into_iter().zip(v.layers_mut()));
            for (((_, p), (_, g)), ((_, m), (_, v))) in layers {
                for (((p, g), m), v) in p.params_mut().into_iter().zip(g.params()).zip(m.params_mut()).zip(v.params_mut()) {
                    for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                        let g = *g as f64;
                        *m = (B1 * *m as f64 + (1.0 - B1) * g) as f32;
                        *v = (B2 * *v as f64 + (1.0 - B2) * g * g) as f32;
                        let (mh, vh) = (*m as f64 / c1, *v as f64 / c2);
                        *p -= (self.lr * mh / (vh.sqrt() + EPS)) as f32;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A loss with a known gradient: L = Σ c ⊙ q (so ∂L/∂q = c).
    fn loss(net: &Mlp, x: &DMatrix<f32>, c: &DMatrix<f32>) -> f64 {
        net.forward(x).component_mul(c).iter().map(|v| *v as f64).sum()
    }

    fn check_gradient(dueling: bool) {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Mlp::init(4, 6, 3, dueling, &mut rng);
        let x = DMatrix::from_fn(4, 5, |_, _| rng.random_range(-1.0f32..1.0));
        let c = DMatrix::from_fn(3, 5, |_, _| rng.random_range(-1.0f32..1.0));
        let (_, trace) = net.forward_traced(&x);
        let grad = net.backward(&trace, &c);
        let h = 1e-3f32;
        let mut worst = 0.0f64;
        let names: Vec<&str> = net.layers().iter().map(|(n, _)| *n).collect();
        for (li, name) in names.iter().enumerate() {
            for pi in 0..2 {
                let n = net.layers()[li].1.params()[pi].len();
                for i in 0..n {
                    let mut plus = net.clone();
                    plus.layers_mut()[li].1.params_mut()[pi][i] += h;
                    let mut minus = net.clone();
                    minus.layers_mut()[li].1.params_mut()[pi][i] -= h;
                    let numeric = (loss(&plus, &x, &c) - loss(&minus, &x, &c)) / (2.0 * h as f64);
                    let analytic = grad.layers()[li].1.params()[pi][i] as f64;
                    let err = (numeric - analytic).abs() / (1.0 + numeric.abs());
                    assert!(err < 2e-2, "{name} param {pi}[{i}]: numeric {numeric}, backprop {analytic}");
                    worst = worst.max(err);
                }
            }
        }
        assert!(worst < 2e-2);
    }

    #[test]
    fn backprop_matches_finite_differences() {
        check_gradient(false);
    }

    #[test]
    fn backprop_matches_finite_differences_through_the_dueling_head() {
        check_gradient(true);
    }

    #[test]
    fn the_dueling_head_centres_the_advantages() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let net = Mlp::init(4, 8, 5, true, &mut rng);
        let x = DMatrix::from_fn(4, 3, |_, _| rng.random_range(-1.0f32..1.0));
        let q = net.forward(&x);
        let h2 = net.forward_traced(&x).1.h2;
        let v = net.value.as_ref().unwrap().forward(&h2);
        for j in 0..3 {
            assert!((q.column(j).mean() - v[(0, j)]).abs() < 1e-5, "mean Q is V");
        }
    }

    #[test]
    fn adam_fits_a_regression() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut net = Mlp::init(2, 16, 1, false, &mut rng);
        let x = DMatrix::from_fn(2, 64, |_, _| rng.random_range(-1.0f32..1.0));
        let target = DMatrix::from_fn(1, 64, |_, j| x[(0, j)] * x[(1, j)] + 0.5 * x[(0, j)]);
        let mse = |net: &Mlp| (net.forward(&x) - &target).iter().map(|d| (*d as f64).powi(2)).sum::<f64>() / 64.0;
        let before = mse(&net);
        let mut opt = Adam::new(1e-2);
        for _ in 0..500 {
            let (q, t) = net.forward_traced(&x);
            let dq = (q - &target) * (2.0 / 64.0);
            let g = net.backward(&t, &dq);
            opt.step(&mut [&mut net], &[g]);
        }
        let after = mse(&net);
        assert!(after < before / 10.0, "MSE {before} → {after}");
    }
}
