//! The Road pane: a bird's-eye view of the road section around the ego — lanes,
//! sidewalks, the ego footprint and heading, pedestrians, parked vehicles, recent trails
//! and constant-velocity predictions — on ratatui's Canvas. A pedestrian hidden from the
//! policy behind a parked vehicle is drawn dimmed and marked `unseen`.

use crosswalk_base::world::Road;
use crosswalk_curation::Step;
use ratatui::style::Color;
use ratatui::symbols::Marker;
use ratatui::widgets::canvas::{Canvas, Circle, Line, Points};
use ratatui::widgets::{Block, Widget};

pub fn road_canvas<'a>(road: &'a Road, step: Option<&'a Step>, block: Block<'a>) -> impl Widget + 'a {
    let ego_x = step.map_or(20.0, |s| s.decision.obs.ego.x);
    let (x0, x1) = (ego_x - 15.0, ego_x + 55.0);
    let (kerb_s, kerb_n) = road.kerbs();
    let outer = road.lanes.iter().map(|l| l.y_center.abs() + l.width / 2.0).fold(kerb_n.max(-kerb_s), f64::max);
    Canvas::default().block(block).marker(Marker::Braille).x_bounds([x0, x1]).y_bounds([-outer - 0.5, outer + 0.5]).paint(move |ctx| {
        for y in [-outer, outer] {
            ctx.draw(&Line { x1: x0, y1: y, x2: x1, y2: y, color: Color::DarkGray });
        }
        for y in [kerb_s, kerb_n] {
            ctx.draw(&Line { x1: x0, y1: y, x2: x1, y2: y, color: Color::Gray });
        }
        // Dashed separators between road lanes.
        let lanes: Vec<_> = road.road_lanes().collect();
        for w in lanes.windows(2) {
            let y = (w[0].y_center + w[1].y_center) / 2.0;
            let dashes: Vec<(f64, f64)> = (0..)
                .map(|i| (x0 - x0.rem_euclid(6.0)) + i as f64 * 6.0)
                .take_while(|x| *x < x1)
                .flat_map(|x| [(x, y), (x + 1.0, y), (x + 2.0, y)])
                .collect();
            ctx.draw(&Points { coords: &dashes, color: Color::DarkGray });
        }
        ctx.draw(&Line { x1: 190.0, y1: kerb_s, x2: 190.0, y2: kerb_n, color: Color::Green });
        let Some(s) = step else { return };
        ctx.layer();
        ctx.draw(&Points { coords: &s.trails.ego, color: Color::Blue });
        for t in &s.trails.pedestrians {
            ctx.draw(&Points { coords: t, color: Color::Magenta });
        }
        let e = &s.decision.obs.ego;
        let (c, sn) = (e.heading.cos(), e.heading.sin());
        let corner = |a: f64, b: f64| (e.x + a * c - b * sn, e.y + a * sn + b * c);
        let (hl, hw) = (e.length / 2.0, e.width / 2.0);
        let pts = [corner(hl, hw), corner(hl, -hw), corner(-hl, -hw), corner(-hl, hw)];
        for i in 0..4 {
            let (a, b) = (pts[i], pts[(i + 1) % 4]);
            ctx.draw(&Line { x1: a.0, y1: a.1, x2: b.0, y2: b.1, color: Color::Cyan });
        }
        let front = corner(hl, 0.0);
        ctx.draw(&Line {
            x1: front.0,
            y1: front.1,
            x2: front.0 + e.speed * 2.0 * c,
            y2: front.1 + e.speed * 2.0 * sn,
            color: Color::LightCyan,
        });
        for p in &s.decision.obs.pedestrians {
            ctx.draw(&Circle { x: p.x, y: p.y, radius: 0.5, color: if p.crossing { Color::Red } else { Color::Yellow } });
            if p.vx != 0.0 || p.vy != 0.0 {
                ctx.draw(&Line { x1: p.x, y1: p.y, x2: p.x + p.vx * 3.0, y2: p.y + p.vy * 3.0, color: Color::LightRed });
            }
            ctx.print(p.x + 0.8, p.y + 0.6, p.id.clone());
        }
        for v in &s.decision.obs.parked {
            let (xa, xb, ya, yb) = (v.x - v.length / 2.0, v.x + v.length / 2.0, v.y - v.width / 2.0, v.y + v.width / 2.0);
            for (a, b, c, d) in [(xa, ya, xb, ya), (xb, ya, xb, yb), (xb, yb, xa, yb), (xa, yb, xa, ya)] {
                ctx.draw(&Line { x1: a, y1: b, x2: c, y2: d, color: Color::Gray });
            }
            ctx.print(xa + 0.3, v.y - 0.3, "P");
        }
        for p in &s.decision.unseen {
            ctx.draw(&Circle { x: p.x, y: p.y, radius: 0.5, color: Color::DarkGray });
            ctx.print(
                p.x + 0.8,
                p.y + 0.6,
                ratatui::text::Line::styled(format!("{} unseen", p.id), ratatui::style::Style::default().fg(Color::DarkGray)),
            );
        }
        for v in &s.decision.obs.vehicles {
            ctx.draw(&Line { x1: v.x - 2.25, y1: v.y, x2: v.x + 2.25, y2: v.y, color: Color::White });
        }
        ctx.print(e.x - hl, e.y - hw - 1.2, "ego");
    })
}
