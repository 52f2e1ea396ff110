//! Frames and contact snapshots of a simulation, as Parquet tables.
//!
//! `frames.parquet`: one row per particle per frame, columns
//! `time, id, x, y, z, vx, vy, vz, wx, wy, wz, radius, species, tag,
//! angle, length` (SI units in the field metadata; 2D runs have
//! z = vz = wx = wy = 0; `angle` is a 2D particle's orientation about z, 0
//! in 3D; `length` the core segment of an elongated particle, a 2D
//! rounded-cap rectangle, whose `radius` is then its bounding radius
//! L/2 + R′; 0 for disks and spheres).
//! `contacts.parquet`: one row per touching contact per snapshot.

use crate::table::{Cell, ColType::*, StoreError, TableMark, TableSchema, TableWriter, col};
use std::path::Path;

/// File names of a simulation's output directory.
pub const FRAMES_FILE: &str = "frames.parquet";
pub const CONTACTS_FILE: &str = "contacts.parquet";

/// The columns of `frames.parquet`, spelled once (readers use these).
pub mod frame {
    use crate::table::{ColType::*, Column, col};
    pub const TIME: Column = col("time", F64, "s");
    pub const ID: Column = col("id", U64, "");
    pub const X: Column = col("x", F64, "m");
    pub const Y: Column = col("y", F64, "m");
    pub const Z: Column = col("z", F64, "m");
    pub const VX: Column = col("vx", F64, "m/s");
    pub const VY: Column = col("vy", F64, "m/s");
    pub const VZ: Column = col("vz", F64, "m/s");
    pub const WX: Column = col("wx", F64, "rad/s");
    pub const WY: Column = col("wy", F64, "rad/s");
    pub const WZ: Column = col("wz", F64, "rad/s");
    pub const RADIUS: Column = col("radius", F64, "m");
    pub const SPECIES: Column = col("species", U32, "");
    pub const TAG: Column = col("tag", U32, "");
    pub const ANGLE: Column = col("angle", F64, "rad");
    pub const LENGTH: Column = col("length", F64, "m");
    /// In file order.
    pub const ALL: [Column; 16] = [
        TIME, ID, X, Y, Z, VX, VY, VZ, WX, WY, WZ, RADIUS, SPECIES, TAG, ANGLE, LENGTH,
    ];
}

pub fn frames_schema() -> TableSchema {
    TableSchema {
        name: "frames",
        columns: frame::ALL.to_vec(),
    }
}

pub fn contacts_schema() -> TableSchema {
    TableSchema {
        name: "contacts",
        columns: vec![
            col("time", F64, "s"),
            col("i", U64, ""),
            // partner particle id, or -1 for a wall contact
            col("j", I64, ""),
            // wall index, or -1 for a particle pair
            col("wall", I64, ""),
            col("px", F64, "m"),
            col("py", F64, "m"),
            col("pz", F64, "m"),
            col("nx", F64, ""),
            col("ny", F64, ""),
            col("nz", F64, ""),
            col("lx", F64, "m"),
            col("ly", F64, "m"),
            col("lz", F64, "m"),
            col("overlap", F64, "m"),
            col("fn", F64, "N"),
            col("ftx", F64, "N"),
            col("fty", F64, "N"),
            col("ftz", F64, "N"),
            col("sliding", Bool, ""),
            // elongated bodies in the contact (0 disk–disk/sphere, 1 disk–rcr
            // or rcr–wall, 2 rcr–rcr): the contact type of partial tensors
            col("elongated", U32, ""),
            // the second point of a two-point (side–side) contact
            col("second", Bool, ""),
        ],
    }
}

/// Plain particle row (the store knows no engine types).
pub struct ParticleRow {
    pub id: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    pub radius: f64,
    pub species: u32,
    pub tag: u32,
    /// Orientation about z (rad; 0 in 3D).
    pub angle: f64,
    /// Core segment length (0 for disks and spheres).
    pub length: f64,
}

pub struct ContactRow {
    pub i: u64,
    pub j: i64,
    pub wall: i64,
    pub point: [f64; 3],
    pub normal: [f64; 3],
    pub branch: [f64; 3],
    pub overlap: f64,
    pub fn_mag: f64,
    pub ft: [f64; 3],
    pub sliding: bool,
    pub elongated: u32,
    pub second: bool,
}

/// Writer of `frames.parquet` and (if asked) `contacts.parquet` in a directory.
pub struct SimWriter {
    frames: TableWriter,
    contacts: Option<TableWriter>,
}

impl SimWriter {
    pub fn create(
        dir: &Path,
        with_contacts: bool,
        meta: &[(String, String)],
    ) -> Result<Self, StoreError> {
        let frames = TableWriter::create(&dir.join(FRAMES_FILE), frames_schema(), meta)?;
        let contacts = if with_contacts {
            Some(TableWriter::create(
                &dir.join(CONTACTS_FILE),
                contacts_schema(),
                meta,
            )?)
        } else {
            None
        };
        Ok(SimWriter { frames, contacts })
    }

    /// Checkpoint both tables into parts in `dir` ([`TableWriter::checkpoint`]):
    /// (frames, contacts if written).
    pub fn checkpoint(&mut self, dir: &Path) -> Result<(TableMark, Option<TableMark>), StoreError> {
        let f = self.frames.checkpoint(dir)?;
        let c = match self.contacts.as_mut() {
            Some(c) => Some(c.checkpoint(dir)?),
            None => None,
        };
        Ok((f, c))
    }

    /// Go on after a checkpoint ([`TableWriter::resume`]).
    pub fn resume(
        dir: &Path,
        meta: &[(String, String)],
        parts: &Path,
        marks: (TableMark, Option<TableMark>),
    ) -> Result<Self, StoreError> {
        let frames = TableWriter::resume(
            &dir.join(FRAMES_FILE),
            frames_schema(),
            meta,
            parts,
            marks.0,
        )?;
        let contacts = match marks.1 {
            Some(m) => Some(TableWriter::resume(
                &dir.join(CONTACTS_FILE),
                contacts_schema(),
                meta,
                parts,
                m,
            )?),
            None => None,
        };
        Ok(SimWriter { frames, contacts })
    }

    pub fn frame(
        &mut self,
        time: f64,
        rows: impl Iterator<Item = ParticleRow>,
    ) -> Result<(), StoreError> {
        for r in rows {
            let [x, y, z] = r.position;
            let [vx, vy, vz] = r.velocity;
            let [wx, wy, wz] = r.omega;
            self.frames.push(&[
                Cell::F64(time),
                Cell::U64(r.id),
                Cell::F64(x),
                Cell::F64(y),
                Cell::F64(z),
                Cell::F64(vx),
                Cell::F64(vy),
                Cell::F64(vz),
                Cell::F64(wx),
                Cell::F64(wy),
                Cell::F64(wz),
                Cell::F64(r.radius),
                Cell::U32(r.species),
                Cell::U32(r.tag),
                Cell::F64(r.angle),
                Cell::F64(r.length),
            ])?;
        }
        Ok(())
    }

    pub fn contacts(
        &mut self,
        time: f64,
        rows: impl Iterator<Item = ContactRow>,
    ) -> Result<(), StoreError> {
        let Some(w) = self.contacts.as_mut() else {
            return Ok(());
        };
        for c in rows {
            w.push(&[
                Cell::F64(time),
                Cell::U64(c.i),
                Cell::I64(c.j),
                Cell::I64(c.wall),
                Cell::F64(c.point[0]),
                Cell::F64(c.point[1]),
                Cell::F64(c.point[2]),
                Cell::F64(c.normal[0]),
                Cell::F64(c.normal[1]),
                Cell::F64(c.normal[2]),
                Cell::F64(c.branch[0]),
                Cell::F64(c.branch[1]),
                Cell::F64(c.branch[2]),
                Cell::F64(c.overlap),
                Cell::F64(c.fn_mag),
                Cell::F64(c.ft[0]),
                Cell::F64(c.ft[1]),
                Cell::F64(c.ft[2]),
                Cell::Bool(c.sliding),
                Cell::U32(c.elongated),
                Cell::Bool(c.second),
            ])?;
        }
        Ok(())
    }

    /// Publish both files; returns (frame rows, contact rows).
    pub fn finish(self) -> Result<(u64, u64), StoreError> {
        let nf = self.frames.rows();
        self.frames.finish()?;
        let nc = match self.contacts {
            Some(c) => {
                let n = c.rows();
                c.finish()?;
                n
            }
            None => 0,
        };
        Ok((nf, nc))
    }
}
