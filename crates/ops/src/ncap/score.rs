//! How a driven case is scored: avoided, or the impact speed and the share of the test
//! speed taken off before it, as a colour band and its points in the five-colour grid
//! Euro NCAP draws its AEB VRU results in (green, yellow, orange, brown, red).
//!
//! The bands here are crosswalk's, by the share of the test speed removed before the impact:
//! green avoided; yellow at least 75 %; orange at least 50 %; brown at least 25 %; red less.
//! Their points are the grid's: 1, 0.75, 0.5, 0.25 and 0 of the case's. The protocol's
//! own criteria per test speed are in the Euro NCAP Assessment Protocol – Vulnerable Road
//! User Protection (its AEB VRU section); `PROTOCOL` names it in every report.

use serde::Serialize;

/// What the report names as the assessment it follows.
pub const PROTOCOL: &str = "the five-colour grid of the Euro NCAP Assessment Protocol – Vulnerable Road User Protection \
(AEB VRU section), with crosswalk's bands by the share of the test speed removed (see docs/ncap.md)";

/// Slower than this at the impact, m/s, the ego stood: the VRU ran into it, which the
/// grid counts as avoided (crosswalk's outcome stays the collision).
pub const STANDSTILL: f64 = 0.1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Band {
    Green,
    Yellow,
    Orange,
    Brown,
    Red,
}

impl Band {
    /// The band of a case driven at `test` m/s that hit the VRU at `impact` m/s (None:
    /// avoided).
    pub fn of(test: f64, impact: Option<f64>) -> Band {
        // Avoided, or at a standstill when the VRU ran into the ego.
        let Some(v) = impact.filter(|v| *v >= STANDSTILL) else { return Band::Green };
        let removed = if test > 0.0 { 1.0 - v / test } else { 0.0 };
        match removed {
            r if r >= 0.75 => Band::Yellow,
            r if r >= 0.5 => Band::Orange,
            r if r >= 0.25 => Band::Brown,
            _ => Band::Red,
        }
    }

    pub fn points(self) -> f64 {
        match self {
            Band::Green => 1.0,
            Band::Yellow => 0.75,
            Band::Orange => 0.5,
            Band::Brown => 0.25,
            Band::Red => 0.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Band::Green => "green",
            Band::Yellow => "yellow",
            Band::Orange => "orange",
            Band::Brown => "brown",
            Band::Red => "red",
        }
    }

    /// Its colour in the matrix (as Euro NCAP draws it).
    pub fn rgb(self) -> &'static str {
        match self {
            Band::Green => "#38a534",
            Band::Yellow => "#f5d100",
            Band::Orange => "#f08a00",
            Band::Brown => "#8b5a2b",
            Band::Red => "#d7191c",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_is_the_share_of_the_test_speed_taken_off() {
        let v = 40.0 / 3.6;
        assert_eq!(Band::of(v, None), Band::Green);
        assert_eq!(Band::of(v, Some(0.05)), Band::Green, "standing when it was hit");
        assert_eq!(Band::of(v, Some(0.2 * v)), Band::Yellow);
        assert_eq!(Band::of(v, Some(0.25 * v)), Band::Yellow);
        assert_eq!(Band::of(v, Some(0.4 * v)), Band::Orange);
        assert_eq!(Band::of(v, Some(0.7 * v)), Band::Brown);
        assert_eq!(Band::of(v, Some(v)), Band::Red);
        assert_eq!(Band::of(v, Some(0.9 * v)).points(), 0.0);
        assert_eq!(Band::Orange.points(), 0.5);
    }
}
