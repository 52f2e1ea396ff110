//! Result tables declared once: the file name, the Parquet table name and the
//! columns (name, type, unit). Studies write them, the report reads them, by
//! the same constants; no column name is spelled anywhere else.
//!
//! A table's [`TableDecl::fingerprint`] hashes its declaration, so a stage's
//! cache key covers exactly the tables it writes or reads: editing one table
//! re-runs what touches it and nothing else.

pub use store::{ColType, Column, TableSchema};

/// One published or intermediate table.
#[derive(Debug, PartialEq)]
pub struct TableDecl {
    /// File name (`summary.parquet`), under `results/<experiment>/` when published.
    pub file: &'static str,
    /// Table name in the Parquet metadata (`kiln_summary`).
    pub name: &'static str,
    /// What one row is.
    pub description: &'static str,
    pub columns: &'static [Column],
}

impl TableDecl {
    /// The store's schema of this table.
    pub fn schema(&self) -> TableSchema {
        TableSchema {
            name: self.name,
            columns: self.columns.to_vec(),
        }
    }
    /// Hash of the declaration (file, name, columns with types and units).
    pub fn fingerprint(&self) -> String {
        let mut s = format!("{}\n{}\n", self.file, self.name);
        for c in self.columns {
            s.push_str(&format!("{}:{:?}:{}\n", c.name, c.ty, c.unit));
        }
        store::hash_bytes(s.as_bytes())
    }
    /// The column names, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.columns.iter().map(|c| c.name).collect()
    }
}

/// Declares a table: a module with one `Column` constant per column and
/// `TABLE`, the [`TableDecl`].
///
/// ```
/// contract::table! {
///     /// One row per run.
///     pub mod summary = "summary.parquet", "demo_summary" {
///         TASK: "task", Str, "";
///         SPEED: "speed", F64, "m/s";
///     }
/// }
/// assert_eq!(summary::TABLE.names(), ["task", "speed"]);
/// assert_eq!(summary::SPEED.unit, "m/s");
/// ```
#[macro_export]
macro_rules! table {
    (
        $(#[doc = $doc:literal])*
        $vis:vis mod $m:ident = $file:literal, $name:literal {
            $( $(#[$cm:meta])* $c:ident : $cname:literal, $ty:ident, $unit:literal; )*
        }
    ) => {
        $(#[doc = $doc])*
        $vis mod $m {
            #[allow(unused_imports)]
            use $crate::table::{ColType, Column};
            $( $(#[$cm])* pub const $c: Column = Column { name: $cname, ty: ColType::$ty, unit: $unit }; )*
            /// The table's declaration.
            pub const TABLE: $crate::TableDecl = $crate::TableDecl {
                file: $file,
                name: $name,
                description: concat!($($doc),*),
                columns: &[ $( $c ),* ],
            };
        }
    };
}

#[cfg(test)]
mod tests {
    crate::table! {
        /// Test rows.
        mod t = "t.parquet", "t_table" {
            A: "a", F64, "m";
            B: "b", U64, "";
        }
    }
    crate::table! {
        /// Test rows, one unit changed.
        mod u = "t.parquet", "t_table" {
            A: "a", F64, "mm";
            B: "b", U64, "";
        }
    }

    #[test]
    fn fingerprint_follows_the_declaration() {
        assert_eq!(t::TABLE.names(), ["a", "b"]);
        assert_ne!(t::TABLE.fingerprint(), u::TABLE.fingerprint());
        assert_eq!(t::TABLE.fingerprint(), t::TABLE.fingerprint());
        assert_eq!(t::TABLE.schema().columns.len(), 2);
        assert_eq!(t::TABLE.description, " Test rows.");
    }
}
