use scout_sim::World;
use scout_sim::geom::Vec2;
use scout_sim::world::Obstacle;
use scout_telemetry::WorldInfo;

/// Points on the outline the dashboard draws for a circular obstacle.
const CIRCLE_POINTS: usize = 12;

/// The world's obstacles as outlines for the dashboard's track view (`None`: the world's
/// datum puts its origin off the globe).
pub fn world_info(world: &World) -> Option<WorldInfo> {
    let origin = world.datum.geo_point(Vec2::default())?;
    let obstacles = world
        .obstacles
        .iter()
        .map(|o| match o {
            Obstacle::Circle { c, r } => (0..CIRCLE_POINTS)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / CIRCLE_POINTS as f64;
                    [c.x + r * a.cos(), c.y + r * a.sin()]
                })
                .collect(),
            Obstacle::Polygon { points } | Obstacle::Wall { points } => {
                points.iter().map(|p| [p.x, p.y]).collect()
            }
        })
        .collect();
    Some(WorldInfo {
        name: world.name.clone(),
        origin,
        obstacles,
    })
}
