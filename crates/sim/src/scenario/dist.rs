//! Seeded distributions for scenario parameters.

use crosswalk_base::error::BadInput;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// A scalar that is fixed or drawn per seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dist {
    Fixed(f64),
    Uniform {
        low: f64,
        high: f64,
    },
    /// Normal, clamped into [min, max]; an open side is infinite, `null` in JSON (which
    /// has no infinity), and read back as such (a batch's worker process gets its
    /// scenarios as JSON).
    Normal {
        mean: f64,
        sd: f64,
        #[serde(deserialize_with = "or_neg_infinity")]
        min: f64,
        #[serde(deserialize_with = "or_infinity")]
        max: f64,
    },
}

fn or_neg_infinity<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NEG_INFINITY))
}

fn or_infinity<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

impl Dist {
    pub fn sample<R: Rng>(&self, rng: &mut R) -> f64 {
        match *self {
            Dist::Fixed(v) => v,
            Dist::Uniform { low, high } => {
                if high > low {
                    rng.random_range(low..high)
                } else {
                    low
                }
            }
            Dist::Normal { mean, sd, min, max } => {
                let v = if sd > 0.0 { Normal::new(mean, sd).map(|n| n.sample(rng)).unwrap_or(mean) } else { mean };
                v.clamp(min, max)
            }
        }
    }

    /// Its middle value: the fixed one, the midpoint of a uniform, a normal's mean.
    pub fn mean(&self) -> f64 {
        match *self {
            Dist::Fixed(v) => v,
            Dist::Uniform { low, high } => 0.5 * (low + high),
            Dist::Normal { mean, .. } => mean,
        }
    }

    /// Smallest and largest value the distribution can produce.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            Dist::Fixed(v) => (v, v),
            Dist::Uniform { low, high } => (low, high),
            Dist::Normal { min, max, .. } => (min, max),
        }
    }

    /// Parse a TOML value: a number, `{ uniform = [a, b] }` or
    /// `{ normal = [mean, sd], min = .., max = .. }`.
    pub fn from_toml(v: &toml::Value) -> Result<Dist, BadInput> {
        let num = |v: &toml::Value| match v {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        if let Some(f) = num(v) {
            return finite(f).map(Dist::Fixed);
        }
        let table = v.as_table().ok_or_else(|| {
            BadInput(format!("expected a number, {{ uniform = [low, high] }} or {{ normal = [mean, sd] }}, found {}", v.type_str()))
        })?;
        let pair = |key: &str| -> Result<(f64, f64), BadInput> {
            let arr = table[key].as_array().filter(|a| a.len() == 2).ok_or_else(|| BadInput(format!("`{key}` takes two numbers")))?;
            match (num(&arr[0]), num(&arr[1])) {
                (Some(a), Some(b)) => Ok((finite(a)?, finite(b)?)),
                _ => Err(BadInput(format!("`{key}` takes two numbers"))),
            }
        };
        let bound = |key: &str, default: f64| -> Result<f64, BadInput> {
            match table.get(key) {
                None => Ok(default),
                Some(v) => num(v).ok_or_else(|| BadInput(format!("`{key}` must be a number"))).and_then(finite),
            }
        };
        for key in table.keys() {
            if !["uniform", "normal", "min", "max"].contains(&key.as_str()) {
                return Err(BadInput(format!("unknown key `{key}` (expected uniform, normal, min, max)")));
            }
        }
        if table.contains_key("uniform") {
            if table.contains_key("normal") {
                return Err(BadInput("give either `uniform` or `normal`, not both".into()));
            }
            let (low, high) = pair("uniform")?;
            if low > high {
                return Err(BadInput(format!("uniform low {low} is above high {high}")));
            }
            return Ok(Dist::Uniform { low, high });
        }
        if table.contains_key("normal") {
            let (mean, sd) = pair("normal")?;
            if sd < 0.0 {
                return Err(BadInput(format!("normal sd {sd} is negative")));
            }
            let min = bound("min", f64::NEG_INFINITY)?;
            let max = bound("max", f64::INFINITY)?;
            if min > max {
                return Err(BadInput(format!("min {min} is above max {max}")));
            }
            return Ok(Dist::Normal { mean, sd, min, max });
        }
        Err(BadInput("expected `uniform = [low, high]` or `normal = [mean, sd]`".into()))
    }
}

fn finite(f: f64) -> Result<f64, BadInput> {
    if f.is_finite() {
        Ok(f)
    } else {
        Err(BadInput(format!("{f} is not a finite number")))
    }
}

#[cfg(test)]
mod tests {

    /// An open-ended normal survives JSON (the worker processes' wire), its infinities too.
    #[test]
    fn an_open_normal_round_trips_through_json() {
        let d = Dist::Normal { mean: 2.0, sd: 0.5, min: 0.0, max: f64::INFINITY };
        let text = serde_json::to_string(&d).unwrap();
        assert_eq!(serde_json::from_str::<Dist>(&text).unwrap(), d, "{text}");
        let d = Dist::Normal { mean: 2.0, sd: 0.5, min: f64::NEG_INFINITY, max: 3.0 };
        assert_eq!(serde_json::from_str::<Dist>(&serde_json::to_string(&d).unwrap()).unwrap(), d);
    }

    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn parse(s: &str) -> Result<Dist, BadInput> {
        let v: toml::Table = toml::from_str(&format!("v = {s}")).unwrap();
        Dist::from_toml(&v["v"])
    }

    #[test]
    fn parses_forms() {
        assert_eq!(parse("3").unwrap(), Dist::Fixed(3.0));
        assert_eq!(parse("{ uniform = [1.2, 1.6] }").unwrap(), Dist::Uniform { low: 1.2, high: 1.6 });
        assert_eq!(parse("{ normal = [2.0, 0.5], min = 0 }").unwrap(), Dist::Normal { mean: 2.0, sd: 0.5, min: 0.0, max: f64::INFINITY });
        assert!(parse("{ uniform = [2, 1] }").unwrap_err().0.contains("above"));
        assert!(parse("\"x\"").unwrap_err().0.contains("expected a number"));
        assert!(parse("{ unifrom = [1, 2] }").unwrap_err().0.contains("unifrom"));
    }

    #[test]
    fn samples_stay_in_bounds_and_repeat_per_seed() {
        let d = Dist::Normal { mean: 2.0, sd: 3.0, min: 0.0, max: 4.0 };
        let u = Dist::Uniform { low: 50.0, high: 100.0 };
        let mut a = ChaCha8Rng::seed_from_u64(7);
        let mut b = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1000 {
            let x = d.sample(&mut a);
            assert!((0.0..=4.0).contains(&x));
            assert_eq!(x, d.sample(&mut b));
            let y = u.sample(&mut a);
            assert!((50.0..100.0).contains(&y));
            assert_eq!(y, u.sample(&mut b));
        }
    }
}
