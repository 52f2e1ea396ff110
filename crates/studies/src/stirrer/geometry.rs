//! The stirrer's geometry and kinematics derived from the parameters, and
//! every problem with them (checked when the pipeline is loaded, for every
//! grid point of every profile, so a screw that does not fit the vessel or
//! turns the wrong way is an input error, not a failed or jammed run).

use super::StirrerParams;
use dem::mesh::{Helicoid, MeshError, TriangleMesh, shaft};

pub(crate) struct Geometry {
    pub p: StirrerParams,
    pub vessel_radius: f64,
}

impl Geometry {
    /// The geometry of the parameters, unchecked ([`Geometry::problems`]).
    pub fn of(p: StirrerParams) -> Self {
        Geometry {
            vessel_radius: 0.5 * p.D,
            p,
        }
    }

    /// The geometry, or every problem with the parameters.
    pub fn new(p: StirrerParams) -> Result<Self, String> {
        let g = Geometry::of(p);
        let problems = g.problems();
        if problems.is_empty() {
            Ok(g)
        } else {
            Err(problems
                .iter()
                .map(|(k, m)| format!("{k}: {m}"))
                .collect::<Vec<_>>()
                .join("; "))
        }
    }

    /// Every problem, with the parameter it is reported on.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let p = &self.p;
        let mut out = vec![];
        let r_screw = 0.5 * p.screw_outer_diameter;
        if r_screw >= self.vessel_radius {
            out.push((
                "D",
                format!(
                    "the screw intersects the vessel: its flight reaches r = {} m, the vessel's wall is at r = D/2 = {} m (D must exceed screw_outer_diameter = {} m)",
                    r_screw, self.vessel_radius, p.screw_outer_diameter
                ),
            ));
        }
        if p.shaft_diameter >= p.screw_outer_diameter {
            out.push((
                "shaft_diameter",
                format!(
                    "the shaft ({} m) must be thinner than the screw ({} m)",
                    p.shaft_diameter, p.screw_outer_diameter
                ),
            ));
        }
        if !(p.flight_bottom > 0.0) {
            out.push((
                "flight_bottom",
                format!(
                    "the flight would touch or cut the vessel's bottom (its lowest point at Y = {} m)",
                    p.flight_bottom
                ),
            ));
        }
        let top = self.flight_top();
        if p.lid && top >= p.vessel_height {
            out.push((
                "turns",
                format!(
                    "the screw intersects the lid: {} turns of pitch {} m from Y = {} m reach Y = {:.4} m, the lid is at vessel_height = {} m",
                    p.turns, p.pitch, p.flight_bottom, top, p.vessel_height
                ),
            ));
        }
        let lifting = matches!(
            (p.handedness.as_str(), p.rotation.as_str()),
            ("right", "clockwise") | ("left", "counterclockwise")
        );
        if !lifting {
            let (other_rot, other_hand) = if p.rotation == "clockwise" {
                ("counterclockwise", "left")
            } else {
                ("clockwise", "right")
            };
            out.push((
                "rotation",
                format!(
                    "inconsistent rotation sense: a {}-handed screw turned {} (seen from above) pushes material down, it does not lift it; turn it {other_rot} or make it {other_hand}-handed",
                    p.handedness, p.rotation
                ),
            ));
        }
        let (r_in, r_out) = self.fill_annulus();
        if r_out <= r_in {
            out.push((
                "d",
                format!(
                    "no room for a particle of d = {} m between the shaft (r = {} m) and the vessel's wall (r = {} m)",
                    p.d,
                    0.5 * p.shaft_diameter,
                    self.vessel_radius
                ),
            ));
        }
        for (key, t) in [
            ("plateau_from", p.plateau_from),
            ("ke_from", p.ke_from),
            ("vacf_t0", p.vacf_t0),
            ("vacf_stationary_from", p.vacf_stationary_from),
        ] {
            if t >= p.rotation_time {
                out.push((
                    key,
                    format!(
                        "{t} s is not before the end of the rotation (rotation_time = {} s)",
                        p.rotation_time
                    ),
                ));
            }
        }
        if p.vacf_stationary_to < p.vacf_stationary_from {
            out.push((
                "vacf_stationary_to",
                format!(
                    "the stationary VACF's origins run from {} s to {} s: the end is before the start",
                    p.vacf_stationary_from, p.vacf_stationary_to
                ),
            ));
        }
        if !(p.frame_interval >= p.dt) {
            out.push((
                "frame_interval",
                format!(
                    "a frame interval of {} s is shorter than the time step {} s",
                    p.frame_interval, p.dt
                ),
            ));
        }
        for m in self.helicoid().problems() {
            out.push(("pitch", format!("the helicoid: {m}")));
        }
        out
    }

    /// The flight: the spec's helicoid, its lowest point at `flight_bottom`.
    pub fn helicoid(&self) -> Helicoid {
        let p = &self.p;
        Helicoid {
            r_inner: 0.5 * p.shaft_diameter,
            r_outer: 0.5 * p.screw_outer_diameter,
            pitch: p.pitch,
            thickness: p.flight_thickness,
            y0: p.flight_bottom + 0.5 * p.flight_thickness,
            turns: p.turns,
            right_handed: p.handedness == "right",
            segments_per_turn: p.segments_per_turn as usize,
            radial: p.radial_segments as usize,
        }
    }

    /// The highest point of the flight.
    pub fn flight_top(&self) -> f64 {
        let p = &self.p;
        p.flight_bottom + p.turns * p.pitch + p.flight_thickness
    }

    pub fn flight(&self) -> Result<TriangleMesh, MeshError> {
        self.helicoid().mesh()
    }

    /// The shaft from the bottom to the lid (or to the flight's top + one
    /// pitch without a lid).
    pub fn shaft(&self) -> Result<TriangleMesh, MeshError> {
        let p = &self.p;
        let top = if p.lid {
            p.vessel_height
        } else {
            self.flight_top() + p.pitch
        };
        shaft(0.5 * p.shaft_diameter, 0.0, top, p.shaft_segments as usize)
    }

    /// λ = (D − D_s)/(2d).
    pub fn lambda(&self) -> f64 {
        (self.p.D - self.p.screw_outer_diameter) / (2.0 * self.p.d)
    }

    /// |ω| in rad/s.
    pub fn omega(&self) -> f64 {
        self.p.omega_rpm * std::f64::consts::TAU / 60.0
    }

    /// The screw's angular velocity about +Y (clockwise seen from above is negative).
    pub fn angular_velocity(&self) -> f64 {
        if self.p.rotation == "clockwise" {
            -self.omega()
        } else {
            self.omega()
        }
    }

    /// The mass of one sphere.
    pub fn mass(&self) -> f64 {
        self.p.density * std::f64::consts::PI / 6.0 * self.p.d.powi(3)
    }

    /// The bottom and top of the release layer of a batch of `count` above
    /// `level` (centre heights).
    pub fn release_layer(&self, level: f64, count: usize) -> (f64, f64) {
        let p = &self.p;
        let (r_in, r_out) = self.fill_annulus();
        let area = std::f64::consts::PI * (r_out * r_out - r_in * r_in);
        let volume = count as f64 * std::f64::consts::PI / 6.0 * p.d.powi(3);
        let lo = level + p.fill_gap + 0.5 * p.d;
        (lo, lo + volume / (p.fill_fraction * area.max(1e-12)))
    }

    /// Radii between which particle centres are released.
    pub fn fill_annulus(&self) -> (f64, f64) {
        let r = 0.5 * self.p.d;
        (0.5 * self.p.shaft_diameter + r, self.vessel_radius - r)
    }

    pub fn steps_per_frame(&self) -> u64 {
        ((self.p.frame_interval / self.p.dt).round() as u64).max(1)
    }

    /// Frames after the one at the start.
    pub fn frames(&self) -> u64 {
        ((self.p.rotation_time / self.p.frame_interval).round() as u64).max(1)
    }
}
