//! Q-networks on candle: an MLP (DQN), a dueling head (V + A − mean A), and the
//! randomized-prior ensemble (RPF: each member a trainable MLP plus a fixed, randomly
//! initialised prior MLP scaled by β).

use super::encode::OBS_DIM;
use candle_core::{DType, Device, Result, Tensor, D};
use candle_nn::{linear, Linear, Module, VarBuilder, VarMap};
use crosswalk_base::action::Action;
use serde::{Deserialize, Serialize};

/// Weights that cannot be read: a missing or malformed file the user named.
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

struct Mlp {
    l1: Linear,
    l2: Linear,
    out: Linear,
    /// Dueling: a value head beside the advantage head `out`.
    value: Option<Linear>,
}

impl Mlp {
    fn new(vb: VarBuilder, spec: &NetSpec, dueling: bool) -> Result<Mlp> {
        Ok(Mlp {
            l1: linear(spec.obs_dim, spec.hidden, vb.pp("l1"))?,
            l2: linear(spec.hidden, spec.hidden, vb.pp("l2"))?,
            out: linear(spec.hidden, spec.actions, vb.pp("out"))?,
            value: if dueling { Some(linear(spec.hidden, 1, vb.pp("value"))?) } else { None },
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.l2.forward(&self.l1.forward(x)?.relu()?)?.relu()?;
        let a = self.out.forward(&h)?;
        match &self.value {
            None => Ok(a),
            Some(v) => {
                let v = v.forward(&h)?;
                a.broadcast_sub(&a.mean_keepdim(D::Minus1)?)?.broadcast_add(&v)
            }
        }
    }
}

/// A Q-network: one member (DQN, dueling) or an ensemble with priors (RPF).
pub struct QNet {
    pub spec: NetSpec,
    /// Trainable members under `m{k}`, fixed priors under `p{k}` (saved with the weights,
    /// never given to the optimizer).
    pub vars: VarMap,
    members: Vec<Mlp>,
    priors: Vec<Mlp>,
}

impl QNet {
    pub fn new(spec: NetSpec) -> Result<QNet> {
        let dev = Device::Cpu;
        let vars = VarMap::new();
        let vb = VarBuilder::from_varmap(&vars, DType::F32, &dev);
        let dueling = spec.algo == Algo::Dueling;
        let members = (0..spec.members).map(|k| Mlp::new(vb.pp(format!("m{k}")), &spec, dueling)).collect::<Result<Vec<_>>>()?;
        let priors = if spec.algo == Algo::Rpf {
            (0..spec.members).map(|k| Mlp::new(vb.pp(format!("p{k}")), &spec, false)).collect::<Result<Vec<_>>>()?
        } else {
            vec![]
        };
        Ok(QNet { spec, vars, members, priors })
    }

    /// The trainable variables (not the priors).
    pub fn trainable(&self) -> Vec<candle_core::Var> {
        let data = self.vars.data().lock().expect("var map lock");
        let mut v: Vec<(String, candle_core::Var)> =
            data.iter().filter(|(k, _)| k.starts_with('m')).map(|(k, v)| (k.clone(), v.clone())).collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v.into_iter().map(|(_, v)| v).collect()
    }

    /// Q-values of member `k` for a batch [n, obs_dim] → [n, actions].
    pub fn member_q(&self, k: usize, x: &Tensor) -> Result<Tensor> {
        let q = self.members[k].forward(x)?;
        match self.priors.get(k) {
            Some(p) => q + (p.forward(x)?.detach() * self.spec.prior_scale)?,
            None => Ok(q),
        }
    }

    /// The ensemble's mean Q-values.
    pub fn q(&self, x: &Tensor) -> Result<Tensor> {
        let mut sum = self.member_q(0, x)?;
        for k in 1..self.members.len() {
            sum = (sum + self.member_q(k, x)?)?;
        }
        sum / self.members.len() as f64
    }

    pub fn members(&self) -> usize {
        self.members.len()
    }

    /// Copy every trainable weight from `other` (target network update).
    pub fn copy_from(&self, other: &QNet) -> Result<()> {
        let src = other.vars.data().lock().map_err(|_| candle_core::Error::Msg("poisoned".into()))?;
        let dst = self.vars.data().lock().map_err(|_| candle_core::Error::Msg("poisoned".into()))?;
        for (name, var) in dst.iter() {
            if let Some(s) = src.get(name) {
                var.set(s.as_tensor())?;
            }
        }
        Ok(())
    }

    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        self.vars.save(path)?;
        let meta = serde_json::to_string_pretty(&self.spec).map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        std::fs::write(path.with_extension("json"), meta)?;
        Ok(())
    }

    pub fn load(path: &std::path::Path) -> std::result::Result<QNet, LoadError> {
        let meta_path = path.with_extension("json");
        let meta = std::fs::read_to_string(&meta_path).map_err(|e| LoadError(format!("cannot read {}: {e}", meta_path.display())))?;
        let spec: NetSpec = serde_json::from_str(&meta).map_err(|e| LoadError(format!("{}: {e}", meta_path.display())))?;
        let mut net = QNet::new(spec).map_err(|e| LoadError(e.to_string()))?;
        net.vars.load(path).map_err(|e| LoadError(format!("cannot load weights {}: {e}", path.display())))?;
        Ok(net)
    }
}

/// The greedy action of a trained network (ensemble mean for RPF).
pub fn act(net: &QNet, s: &[f32; OBS_DIM]) -> Result<(Action, Vec<f32>)> {
    let x = Tensor::from_slice(s, (1, OBS_DIM), &Device::Cpu)?;
    let q = net.q(&x).and_then(|q| q.squeeze(0)).and_then(|q| q.to_vec1::<f32>())?;
    let best = q.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
    Ok((Action::from_index(best as u8).unwrap_or(Action::Idle), q))
}
