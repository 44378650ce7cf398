//! A trained Q-network as a policy (`dqn:FILE`, `dueling:FILE`, `rpf:FILE`).

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crosswalk_base::action::Action;
use crosswalk_learn::encode::encode;
use crosswalk_learn::net::{act, Algo, QNet};
use std::path::Path;

pub struct DqnPolicy {
    net: QNet,
    spec_name: String,
}

impl DqnPolicy {
    pub fn load(algo: Algo, path: &Path) -> Result<DqnPolicy, PolicyError> {
        let p = path.display().to_string();
        if !path.is_file() {
            return Err(PolicyError::NoWeights { path: p });
        }
        let net = QNet::load(path).map_err(|e| PolicyError::Weights { path: p.clone(), message: e.to_string() })?;
        if net.spec.algo != algo {
            return Err(PolicyError::Weights {
                path: p,
                message: format!("the file holds {} weights, not {}", net.spec.algo.name(), algo.name()),
            });
        }
        Ok(DqnPolicy { net, spec_name: format!("{}:{p}", algo.name()) })
    }
}

impl Policy for DqnPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            name: self.spec_name.clone(),
            backend: "mlp".into(),
            model: Some(format!("{} trained {} steps on {}", self.net.spec.algo.name(), self.net.spec.steps, self.net.spec.scenario)),
            parameters: serde_json::to_value(&self.net.spec).unwrap_or_default(),
        }
    }

    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let s = encode(input.obs, input.road);
        let (action, q) = act(&self.net, &s);
        let qs: Vec<String> = Action::ALL.iter().zip(&q).map(|(a, v)| format!("{} {v:.2}", a.name())).collect();
        Ok(Pending::Ready(Proposal::decided(action, &format!("Q-values: {}.", qs.join(", ")))))
    }
}
