//! VTK XML files of a simulation, for ParaView (and any VTK reader).
//!
//! What is written (`OUT/`):
//! - `particles.pvd`, a time series of `particles_NNNNN.vtu`: one
//!   unstructured grid per frame, one vertex cell per particle, with point
//!   arrays `radius` (m), `velocity` (m/s), `omega` (rad/s), `species`, `tag`
//!   and `id` (use ParaView's Glyph filter, sphere, scale by `radius`,
//!   factor 2, to see the particles at their size);
//! - `contacts.pvd`, a time series of `contacts_NNNNN.vtp` when the run wrote
//!   contact snapshots: one line cell per contact along its branch vector,
//!   centred on the contact point (for a pair of equal radii it runs from
//!   centre to centre; with unequal radii it is shifted by half the radius
//!   difference along the normal; a wall contact runs from the particle's
//!   centre to its mirror image behind the wall), with cell arrays `fn` (N),
//!   `ft` (N, magnitude), `overlap` (m), `sliding` and `wall` (−1 for pairs);
//! - `walls.vtu` when the run recorded its walls: planes as squares and
//!   cylinders as triangulated tubes, sized to the particles' extent (walls
//!   are unbounded in the engine).

use std::path::{Path, PathBuf};
use store::frames::{CONTACTS_FILE, FRAMES_FILE, frame};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, PolyDataPiece,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0} is not a simulation output directory: it has no {FRAMES_FILE}")]
    NotARun(String),
    #[error(transparent)]
    Store(#[from] store::StoreError),
    #[error("{path}: column {column} missing or of the wrong type")]
    Column { path: String, column: String },
    #[error("writing {path}: {message}")]
    Write { path: String, message: String },
}

/// A wall as the engine sees it (unbounded); drawn over the particles' extent.
/// Its own type, not the scenario's `WallKind`: the export reads what a run
/// recorded (`run.json`) and must not depend on the scenario format.
#[derive(Clone, Debug, PartialEq)]
pub enum WallGeometry {
    Plane {
        point: [f64; 3],
        normal: [f64; 3],
    },
    Cylinder {
        point: [f64; 3],
        axis: [f64; 3],
        radius: f64,
    },
    /// A triangle mesh as placed at the start of the run (its motion is not
    /// drawn).
    Mesh {
        triangles: Vec<[[f64; 3]; 3]>,
    },
}

/// What [`export_run`] wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExportSummary {
    pub frames: usize,
    pub contact_snapshots: usize,
    pub walls: usize,
    pub files: Vec<PathBuf>,
}

/// Rows of a table grouped by the value of its `time` column, in file order.
fn by_time(time: &[f64]) -> Vec<(f64, std::ops::Range<usize>)> {
    let mut out: Vec<(f64, std::ops::Range<usize>)> = vec![];
    for (k, &t) in time.iter().enumerate() {
        match out.last_mut() {
            Some((t0, r)) if t0.to_bits() == t.to_bits() => r.end = k + 1,
            _ => out.push((t, k..k + 1)),
        }
    }
    out
}

fn column(t: &store::Table, path: &Path, name: &str) -> Result<Vec<f64>, ExportError> {
    t.f64(name).ok_or_else(|| ExportError::Column {
        path: path.display().to_string(),
        column: name.to_string(),
    })
}

fn write_vtk(data: DataSet, path: &Path) -> Result<(), ExportError> {
    let vtk = Vtk {
        version: Version::Auto,
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data,
        file_path: None,
    };
    let err = |message: String| ExportError::Write {
        path: path.display().to_string(),
        message,
    };
    let mut bytes = vec![];
    vtk.write_xml(&mut bytes).map_err(|e| err(e.to_string()))?;
    store::write_atomic(path, &bytes)?;
    Ok(())
}

/// A `.pvd` collection: (time, file name) per step.
fn write_pvd(path: &Path, steps: &[(f64, String)]) -> Result<(), ExportError> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, f) in steps {
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    store::write_atomic(path, s.as_bytes())?;
    Ok(())
}

fn vectors(name: &str, x: &[f64], y: &[f64], z: &[f64]) -> Attribute {
    let mut v = Vec::with_capacity(3 * x.len());
    for k in 0..x.len() {
        v.extend([x[k], y[k], z[k]]);
    }
    Attribute::vectors(name).with_data(v)
}

fn scalars<T: Into<vtkio::IOBuffer>>(name: &str, v: T) -> Attribute {
    Attribute::scalars(name, 1).with_data(v)
}

/// The tables of one run: where its frames and contact snapshots are (a
/// `repro sim` directory, or the stored outputs of a pipeline task).
#[derive(Clone, Debug, PartialEq)]
pub struct RunFiles {
    pub frames: PathBuf,
    pub contacts: Option<PathBuf>,
}

impl RunFiles {
    /// The files of a `repro sim` output directory.
    pub fn of_dir(dir: &Path) -> Result<RunFiles, ExportError> {
        let frames = dir.join(FRAMES_FILE);
        if !frames.is_file() {
            return Err(ExportError::NotARun(dir.display().to_string()));
        }
        let contacts = Some(dir.join(CONTACTS_FILE)).filter(|p| p.is_file());
        Ok(RunFiles { frames, contacts })
    }
}

/// The particle frames of a run as `.vtu` files plus `particles.pvd`.
fn export_frames(path: &Path, out: &Path, sum: &mut ExportSummary) -> Result<Bounds, ExportError> {
    let t = store::read_table(path)?;
    let c = |name: &str| column(&t, path, name);
    let (time, x, y, z) = (
        c(frame::TIME.name)?,
        c(frame::X.name)?,
        c(frame::Y.name)?,
        c(frame::Z.name)?,
    );
    let (vx, vy, vz) = (c(frame::VX.name)?, c(frame::VY.name)?, c(frame::VZ.name)?);
    let (wx, wy, wz) = (c(frame::WX.name)?, c(frame::WY.name)?, c(frame::WZ.name)?);
    let radius = c(frame::RADIUS.name)?;
    let ints = |name: &str| -> Result<Vec<u64>, ExportError> {
        match t.columns.get(name) {
            Some(store::ColumnData::U64(v)) => Ok(v.clone()),
            Some(store::ColumnData::U32(v)) => Ok(v.iter().map(|&x| x as u64).collect()),
            _ => Err(ExportError::Column {
                path: path.display().to_string(),
                column: name.to_string(),
            }),
        }
    };
    let (id, species, tag) = (
        ints(frame::ID.name)?,
        ints(frame::SPECIES.name)?,
        ints(frame::TAG.name)?,
    );
    let mut bounds = Bounds::default();
    let mut steps = vec![];
    for (k, (time, r)) in by_time(&time).into_iter().enumerate() {
        let n = r.len();
        let mut points = Vec::with_capacity(3 * n);
        for i in r.clone() {
            points.extend([x[i], y[i], z[i]]);
            bounds.add([x[i], y[i], z[i]], radius[i]);
        }
        let piece = UnstructuredGridPiece {
            points: points.into(),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: (0..n as u64).collect(),
                    offsets: (1..=n as u64).collect(),
                },
                types: vec![CellType::Vertex; n],
            },
            data: Attributes {
                point: vec![
                    scalars("radius", radius[r.clone()].to_vec()),
                    vectors("velocity", &vx[r.clone()], &vy[r.clone()], &vz[r.clone()]),
                    vectors("omega", &wx[r.clone()], &wy[r.clone()], &wz[r.clone()]),
                    scalars(
                        "species",
                        species[r.clone()]
                            .iter()
                            .map(|&s| s as u32)
                            .collect::<Vec<u32>>(),
                    ),
                    scalars(
                        "tag",
                        tag[r.clone()]
                            .iter()
                            .map(|&s| s as u32)
                            .collect::<Vec<u32>>(),
                    ),
                    scalars("id", id[r.clone()].to_vec()),
                ],
                cell: vec![],
            },
        };
        let name = format!("particles_{k:05}.vtu");
        let file = out.join(&name);
        write_vtk(DataSet::inline(piece), &file)?;
        sum.files.push(file);
        steps.push((time, name));
    }
    sum.frames = steps.len();
    let pvd = out.join("particles.pvd");
    write_pvd(&pvd, &steps)?;
    sum.files.push(pvd);
    Ok(bounds)
}

/// Contact snapshots as `.vtp` line sets plus `contacts.pvd`.
fn export_contacts(path: &Path, out: &Path, sum: &mut ExportSummary) -> Result<(), ExportError> {
    let t = store::read_table(path)?;
    let c = |name: &str| column(&t, path, name);
    let time = c("time")?;
    let (px, py, pz) = (c("px")?, c("py")?, c("pz")?);
    let (lx, ly, lz) = (c("lx")?, c("ly")?, c("lz")?);
    let (fnm, overlap, wall) = (c("fn")?, c("overlap")?, c("wall")?);
    let (ftx, fty, ftz) = (c("ftx")?, c("fty")?, c("ftz")?);
    let sliding: Vec<u8> = match t.columns.get("sliding") {
        Some(store::ColumnData::Bool(v)) => v.iter().map(|&b| b as u8).collect(),
        _ => vec![0; time.len()],
    };
    let mut steps = vec![];
    for (k, (time, r)) in by_time(&time).into_iter().enumerate() {
        let n = r.len();
        let mut points = Vec::with_capacity(6 * n);
        for i in r.clone() {
            let (p, l) = ([px[i], py[i], pz[i]], [lx[i], ly[i], lz[i]]);
            points.extend((0..3).map(|a| p[a] - 0.5 * l[a]));
            points.extend((0..3).map(|a| p[a] + 0.5 * l[a]));
        }
        let ft: Vec<f64> = r
            .clone()
            .map(|i| (ftx[i] * ftx[i] + fty[i] * fty[i] + ftz[i] * ftz[i]).sqrt())
            .collect();
        let piece = PolyDataPiece {
            points: points.into(),
            lines: Some(VertexNumbers::XML {
                connectivity: (0..2 * n as u64).collect(),
                offsets: (1..=n as u64).map(|k| 2 * k).collect(),
            }),
            data: Attributes {
                point: vec![],
                cell: vec![
                    scalars("fn", fnm[r.clone()].to_vec()),
                    scalars("ft", ft),
                    scalars("overlap", overlap[r.clone()].to_vec()),
                    scalars("sliding", sliding[r.clone()].to_vec()),
                    scalars(
                        "wall",
                        wall[r.clone()]
                            .iter()
                            .map(|&w| w as i64)
                            .collect::<Vec<i64>>(),
                    ),
                ],
            },
            ..Default::default()
        };
        let name = format!("contacts_{k:05}.vtp");
        let file = out.join(&name);
        write_vtk(DataSet::inline(piece), &file)?;
        sum.files.push(file);
        steps.push((time, name));
    }
    sum.contact_snapshots = steps.len();
    let pvd = out.join("contacts.pvd");
    write_pvd(&pvd, &steps)?;
    sum.files.push(pvd);
    Ok(())
}

/// Axis-aligned bounds of the particles over all frames.
#[derive(Clone, Copy, Debug)]
struct Bounds {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds {
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
        }
    }
}

impl Bounds {
    fn add(&mut self, p: [f64; 3], r: f64) {
        for a in 0..3 {
            self.lo[a] = self.lo[a].min(p[a] - r);
            self.hi[a] = self.hi[a].max(p[a] + r);
        }
    }
    fn centre(&self) -> [f64; 3] {
        [0, 1, 2].map(|a| 0.5 * (self.lo[a] + self.hi[a]))
    }
    fn diagonal(&self) -> f64 {
        (0..3)
            .map(|a| (self.hi[a] - self.lo[a]).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / n)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Two unit vectors perpendicular to `n` and to each other.
fn basis(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u = unit(cross(n, helper));
    (u, cross(n, u))
}

/// Walls as one unstructured grid: a quad per plane, triangles per cylinder,
/// with the cell array `wall` (the wall's index).
fn export_walls(
    walls: &[WallGeometry],
    b: Bounds,
    out: &Path,
    sum: &mut ExportSummary,
) -> Result<(), ExportError> {
    if walls.is_empty() || !b.diagonal().is_finite() {
        return Ok(());
    }
    let (c, half) = (b.centre(), 0.75 * b.diagonal());
    let mut points: Vec<f64> = vec![];
    let (mut conn, mut offsets, mut types, mut index) = (vec![], vec![], vec![], vec![]);
    let mut add = |pts: &[[f64; 3]], cell: CellType, w: usize, points: &mut Vec<f64>| {
        let first = points.len() as u64 / 3;
        for p in pts {
            points.extend(p);
        }
        conn.extend(first..first + pts.len() as u64);
        offsets.push(conn.len() as u64);
        types.push(cell);
        index.push(w as i64);
    };
    for (w, wall) in walls.iter().enumerate() {
        match *wall {
            WallGeometry::Mesh { ref triangles } => {
                for t in triangles {
                    add(t, CellType::Triangle, w, &mut points);
                }
            }
            WallGeometry::Plane { point, normal } => {
                let n = unit(normal);
                let (u, v) = basis(n);
                // the centre of the particles, projected onto the plane
                let d = dot([0, 1, 2].map(|a| c[a] - point[a]), n);
                let o = [0, 1, 2].map(|a| c[a] - d * n[a]);
                let corner =
                    |su: f64, sv: f64| [0, 1, 2].map(|a| o[a] + half * (su * u[a] + sv * v[a]));
                let quad = [
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ];
                add(&quad, CellType::Quad, w, &mut points);
            }
            WallGeometry::Cylinder {
                point,
                axis,
                radius,
            } => {
                let a = unit(axis);
                let (u, v) = basis(a);
                // along the axis over the particles' extent
                let s = dot([0, 1, 2].map(|k| c[k] - point[k]), a);
                let (s0, s1) = (s - 0.5 * b.diagonal(), s + 0.5 * b.diagonal());
                let ring = |s: f64, phi: f64| {
                    [0, 1, 2].map(|k| {
                        point[k] + s * a[k] + radius * (phi.cos() * u[k] + phi.sin() * v[k])
                    })
                };
                const SEGMENTS: usize = 48;
                for q in 0..SEGMENTS {
                    let (p0, p1) = (
                        q as f64 * std::f64::consts::TAU / SEGMENTS as f64,
                        (q + 1) as f64 * std::f64::consts::TAU / SEGMENTS as f64,
                    );
                    add(
                        &[ring(s0, p0), ring(s1, p0), ring(s1, p1)],
                        CellType::Triangle,
                        w,
                        &mut points,
                    );
                    add(
                        &[ring(s0, p0), ring(s1, p1), ring(s0, p1)],
                        CellType::Triangle,
                        w,
                        &mut points,
                    );
                }
            }
        }
    }
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: conn,
                offsets,
            },
            types,
        },
        data: Attributes {
            point: vec![],
            cell: vec![scalars("wall", index)],
        },
    };
    let file = out.join("walls.vtu");
    write_vtk(DataSet::inline(piece), &file)?;
    sum.files.push(file);
    sum.walls = walls.len();
    Ok(())
}

/// The walls a `repro sim` run recorded in its `run.json` (`walls`: a list of
/// `{type: plane, point, normal}` / `{type: cylinder, point, axis, radius}`);
/// none when it recorded none.
pub fn recorded_walls(dir: &Path) -> Vec<WallGeometry> {
    let Ok(text) = std::fs::read_to_string(dir.join("run.json")) else {
        return vec![];
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return vec![];
    };
    let vec3 = |x: &serde_json::Value| -> Option<[f64; 3]> {
        let a = x.as_array()?;
        Some([
            a.first()?.as_f64()?,
            a.get(1)?.as_f64()?,
            a.get(2)?.as_f64()?,
        ])
    };
    v["walls"]
        .as_array()
        .map(|ws| {
            ws.iter()
                .filter_map(|w| match w["type"].as_str()? {
                    "plane" => Some(WallGeometry::Plane {
                        point: vec3(&w["point"])?,
                        normal: vec3(&w["normal"])?,
                    }),
                    "cylinder" => Some(WallGeometry::Cylinder {
                        point: vec3(&w["point"])?,
                        axis: vec3(&w["axis"])?,
                        radius: w["radius"].as_f64()?,
                    }),
                    "mesh" => Some(WallGeometry::Mesh {
                        triangles: w["triangles"]
                            .as_array()?
                            .iter()
                            .map(|t| {
                                let t = t.as_array()?;
                                Some([vec3(t.first()?)?, vec3(t.get(1)?)?, vec3(t.get(2)?)?])
                            })
                            .collect::<Option<Vec<_>>>()?,
                    }),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The walls as `run.json` records them (see [`recorded_walls`]).
pub fn walls_json(walls: &[WallGeometry]) -> serde_json::Value {
    walls
        .iter()
        .map(|w| match w {
            WallGeometry::Plane { point, normal } => {
                serde_json::json!({"type": "plane", "point": point, "normal": normal})
            }
            WallGeometry::Cylinder { point, axis, radius } => {
                serde_json::json!({"type": "cylinder", "point": point, "axis": axis, "radius": radius})
            }
            WallGeometry::Mesh { triangles } => {
                serde_json::json!({"type": "mesh", "triangles": triangles})
            }
        })
        .collect()
}

/// Export a run (frames, contacts when present, walls when given) into `out`
/// (created). The series files of an earlier export into `out`
/// are removed first, so a shorter run leaves no stale frames behind.
pub fn export_run(
    run: &RunFiles,
    out: &Path,
    walls: &[WallGeometry],
) -> Result<ExportSummary, ExportError> {
    std::fs::create_dir_all(out).map_err(|e| ExportError::Write {
        path: out.display().to_string(),
        message: e.to_string(),
    })?;
    if let Ok(rd) = std::fs::read_dir(out) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            let ours = (name.starts_with("particles_") && name.ends_with(".vtu"))
                || (name.starts_with("contacts_") && name.ends_with(".vtp"));
            if ours {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    let mut sum = ExportSummary::default();
    let bounds = export_frames(&run.frames, out, &mut sum)?;
    if let Some(c) = &run.contacts {
        export_contacts(c, out, &mut sum)?;
    }
    export_walls(walls, bounds, out, &mut sum)?;
    Ok(sum)
}
