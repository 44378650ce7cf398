//! Q-networks: an MLP (DQN), a dueling head (V + A − mean A), and the randomized-prior
//! ensemble (RPF: each member a trainable MLP plus a fixed, randomly initialised prior MLP
//! scaled by β). The maths is in `mlp`; the weights files are safetensors.

use super::encode::OBS_DIM;
use super::mlp::Mlp;
use crosswalk_base::action::Action;
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};

/// Weights that cannot be read or written: a missing or malformed file the user named.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct LoadError(String);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    Dqn,
    Dueling,
    Rpf,
}

impl Algo {
    pub fn parse(s: &str) -> Option<Algo> {
        match s {
            "dqn" => Some(Algo::Dqn),
            "dueling" => Some(Algo::Dueling),
            "rpf" => Some(Algo::Rpf),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Algo::Dqn => "dqn",
            Algo::Dueling => "dueling",
            Algo::Rpf => "rpf",
        }
    }
}

/// What a weights file holds besides the tensors (written beside it as FILE.json).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetSpec {
    pub algo: Algo,
    pub obs_dim: usize,
    pub hidden: usize,
    pub actions: usize,
    pub members: usize,
    pub prior_scale: f64,
    pub scenario: String,
    pub steps: u64,
    pub crosswalk_version: String,
}

/// A Q-network: one member (DQN, dueling) or an ensemble with priors (RPF).
#[derive(Debug, Clone, PartialEq)]
pub struct QNet {
    pub spec: NetSpec,
    /// The trainable members, `m{k}` in a weights file.
    pub members: Vec<Mlp>,
    /// RPF's fixed, randomly initialised priors, `p{k}` (saved with the weights, never
    /// trained).
    pub priors: Vec<Mlp>,
}

/// A batch of observations as the networks take it: one column a sample.
pub fn batch(states: &[[f32; OBS_DIM]]) -> DMatrix<f32> {
    DMatrix::from_iterator(OBS_DIM, states.len(), states.iter().flatten().copied())
}

impl QNet {
    /// New weights, drawn from `seed`.
    pub fn new(spec: NetSpec, seed: u64) -> QNet {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dueling = spec.algo == Algo::Dueling;
        let members = (0..spec.members).map(|_| Mlp::init(spec.obs_dim, spec.hidden, spec.actions, dueling, &mut rng)).collect();
        let priors = if spec.algo == Algo::Rpf {
            (0..spec.members).map(|_| Mlp::init(spec.obs_dim, spec.hidden, spec.actions, false, &mut rng)).collect()
        } else {
            vec![]
        };
        QNet { spec, members, priors }
    }

    /// Member `k`'s prior's share of its Q-values for a batch (zero without priors).
    pub fn prior_q(&self, k: usize, x: &DMatrix<f32>) -> Option<DMatrix<f32>> {
        self.priors.get(k).map(|p| p.forward(x) * self.spec.prior_scale as f32)
    }

    /// Q-values of member `k` for a batch (obs_dim × n → actions × n).
    pub fn member_q(&self, k: usize, x: &DMatrix<f32>) -> DMatrix<f32> {
        let q = self.members[k].forward(x);
        match self.prior_q(k, x) {
            Some(p) => q + p,
            None => q,
        }
    }

    /// The ensemble's mean Q-values.
    pub fn q(&self, x: &DMatrix<f32>) -> DMatrix<f32> {
        let mut sum = self.member_q(0, x);
        for k in 1..self.members.len() {
            sum += self.member_q(k, x);
        }
        sum / self.members.len() as f32
    }

    pub fn members(&self) -> usize {
        self.members.len()
    }

    /// Every weight of `other`, priors too (target network update).
    pub fn copy_from(&mut self, other: &QNet) {
        self.members.clone_from(&other.members);
        self.priors.clone_from(&other.priors);
    }

    /// The tensors as a weights file names them: `m{k}.LAYER.weight` (outputs × inputs,
    /// row-major) and `.bias`, then the priors under `p{k}`.
    fn tensors(&self) -> Vec<(String, Vec<usize>, Vec<f32>)> {
        let mut out = Vec::new();
        for (prefix, nets) in [("m", &self.members), ("p", &self.priors)] {
            for (k, net) in nets.iter().enumerate() {
                for (name, layer) in net.layers() {
                    let w = &layer.w;
                    let row_major: Vec<f32> = w.transpose().as_slice().to_vec();
                    out.push((format!("{prefix}{k}.{name}.weight"), vec![w.nrows(), w.ncols()], row_major));
                    out.push((format!("{prefix}{k}.{name}.bias"), vec![layer.b.len()], layer.b.as_slice().to_vec()));
                }
            }
        }
        out
    }

    /// The weights as safetensors (f32), and the spec beside them as FILE.json.
    pub fn save(&self, path: &std::path::Path) -> std::result::Result<(), LoadError> {
        let tensors = self.tensors();
        let bytes: Vec<Vec<u8>> = tensors.iter().map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect()).collect();
        let views = tensors
            .iter()
            .zip(&bytes)
            .map(|((name, shape, _), b)| TensorView::new(Dtype::F32, shape.clone(), b).map(|v| (name.clone(), v)))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| LoadError(format!("cannot write weights {}: {e}", path.display())))?;
        safetensors::serialize_to_file(views, None, path)
            .map_err(|e| LoadError(format!("cannot write weights {}: {e}", path.display())))?;
        let meta = serde_json::to_string_pretty(&self.spec).map_err(|e| LoadError(e.to_string()))?;
        let meta_path = path.with_extension("json");
        std::fs::write(&meta_path, meta).map_err(|e| LoadError(format!("cannot write {}: {e}", meta_path.display())))
    }

    pub fn load(path: &std::path::Path) -> std::result::Result<QNet, LoadError> {
        let meta_path = path.with_extension("json");
        let meta = std::fs::read_to_string(&meta_path).map_err(|e| LoadError(format!("cannot read {}: {e}", meta_path.display())))?;
        let spec: NetSpec = serde_json::from_str(&meta).map_err(|e| LoadError(format!("{}: {e}", meta_path.display())))?;
        let members_ok = if spec.algo == Algo::Rpf { spec.members >= 1 } else { spec.members == 1 };
        if spec.obs_dim != OBS_DIM || spec.actions != 5 || !members_ok {
            return Err(LoadError(format!(
                "{}: a {} network of {} inputs, {} actions and {} members; this crosswalk's are {OBS_DIM} inputs and 5 actions, with one member (RPF: at least one)",
                meta_path.display(),
                spec.algo.name(),
                spec.obs_dim,
                spec.actions,
                spec.members
            )));
        }
        let bad = |m: String| LoadError(format!("cannot load weights {}: {m}", path.display()));
        let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
        let file = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
        let mut net = QNet::new(spec, 0);
        for (prefix, nets) in [("m", &mut net.members), ("p", &mut net.priors)] {
            for (k, mlp) in nets.iter_mut().enumerate() {
                for (name, layer) in mlp.layers_mut() {
                    let (rows, cols) = (layer.w.nrows(), layer.w.ncols());
                    let w = read_f32(&file, &format!("{prefix}{k}.{name}.weight"), &[rows, cols], path)?;
                    layer.w = DMatrix::from_row_slice(rows, cols, &w);
                    let b = read_f32(&file, &format!("{prefix}{k}.{name}.bias"), &[rows], path)?;
                    layer.b = DVector::from_vec(b);
                }
            }
        }
        Ok(net)
    }
}

/// Tensor `name` of the weights file `path`: f32 of shape `shape`.
fn read_f32(file: &SafeTensors, name: &str, shape: &[usize], path: &std::path::Path) -> std::result::Result<Vec<f32>, LoadError> {
    let bad = |m: String| LoadError(format!("cannot load weights {}: {name}: {m}", path.display()));
    let t = file.tensor(name).map_err(|e| bad(e.to_string()))?;
    if t.dtype() != Dtype::F32 || t.shape() != shape {
        return Err(bad(format!("{:?} {:?}, not F32 {shape:?} (does the .json beside it belong to it?)", t.dtype(), t.shape())));
    }
    Ok(t.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

/// The greedy action of a trained network (ensemble mean for RPF), with the Q-values.
pub fn act(net: &QNet, s: &[f32; OBS_DIM]) -> (Action, Vec<f32>) {
    let q: Vec<f32> = net.q(&batch(std::slice::from_ref(s))).iter().copied().collect();
    let best = q.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
    (Action::from_index(best as u8).unwrap_or(Action::Idle), q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(algo: Algo) -> NetSpec {
        NetSpec {
            algo,
            obs_dim: OBS_DIM,
            hidden: 8,
            actions: 5,
            members: if algo == Algo::Rpf { 3 } else { 1 },
            prior_scale: if algo == Algo::Rpf { 50.0 } else { 0.0 },
            scenario: "single-crossing".into(),
            steps: 0,
            crosswalk_version: "test".into(),
        }
    }

    #[test]
    fn weights_round_trip_priors_included() {
        let dir = tempfile::tempdir().unwrap();
        for algo in [Algo::Dqn, Algo::Dueling, Algo::Rpf] {
            let net = QNet::new(spec(algo), 5);
            let path = dir.path().join(format!("{}.safetensors", algo.name()));
            net.save(&path).unwrap();
            let loaded = QNet::load(&path).unwrap();
            assert!(loaded == net, "{}: the loaded net differs", algo.name());
            assert_eq!(loaded.priors.len(), if algo == Algo::Rpf { 3 } else { 0 });
            assert!(QNet::new(spec(algo), 6) != net, "another seed draws other weights");
        }
    }

    #[test]
    fn a_file_that_does_not_match_its_spec_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.safetensors");
        QNet::new(spec(Algo::Dqn), 1).save(&path).unwrap();
        // The .json says 16 hidden units; the tensors have 8.
        let meta = path.with_extension("json");
        let text = std::fs::read_to_string(&meta).unwrap().replace("\"hidden\": 8", "\"hidden\": 16");
        std::fs::write(&meta, text).unwrap();
        let e = QNet::load(&path).unwrap_err().to_string();
        assert!(e.contains("w.safetensors") && e.contains("m0.l1.weight") && e.contains("[8, "), "{e}");
        // A network of another shape than this crosswalk's observation.
        for (from, to) in
            [(format!("\"obs_dim\": {OBS_DIM}"), "\"obs_dim\": 7".to_string()), ("\"members\": 1".into(), "\"members\": 0".into())]
        {
            QNet::new(spec(Algo::Dqn), 1).save(&path).unwrap();
            let text = std::fs::read_to_string(&meta).unwrap().replace(&from, &to);
            std::fs::write(&meta, text).unwrap();
            let e = QNet::load(&path).unwrap_err().to_string();
            assert!(e.contains("w.json") && e.contains("this crosswalk's are"), "{e}");
        }
        // A cut file.
        QNet::new(spec(Algo::Dqn), 1).save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = QNet::load(&path).unwrap_err().to_string();
        assert!(e.starts_with("cannot load weights") && e.contains("w.safetensors"), "{e}");
    }

    #[test]
    fn the_greedy_action_is_the_largest_q_value() {
        let net = QNet::new(spec(Algo::Rpf), 2);
        let s = [0.3f32; OBS_DIM];
        let (action, q) = act(&net, &s);
        let best = q.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        assert_eq!(action.index() as usize, best);
        // The ensemble mean of the members' Q-values, priors included.
        let x = batch(&[s]);
        let mean: f32 = (0..3).map(|k| net.member_q(k, &x)[(0, 0)]).sum::<f32>() / 3.0;
        assert!((q[0] - mean).abs() < 1e-4, "{} vs {mean}", q[0]);
    }
}
