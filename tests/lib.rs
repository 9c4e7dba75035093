//! Helpers shared by the end-to-end tests.

use std::collections::HashMap;
use std::path::Path;

/// A CSV read as text: the header and every row, so columns can be compared exactly.
pub struct TextCsv {
    /// Column name to index.
    pub index: HashMap<String, usize>,
    /// Rows of fields.
    pub rows: Vec<Vec<String>>,
}

impl TextCsv {
    /// Reads `path`; panics with the path on failure (tests only).
    pub fn read(path: &Path) -> Self {
        let mut r =
            csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let index = r
            .headers()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .iter()
            .enumerate()
            .map(|(i, h)| (h.to_string(), i))
            .collect();
        let rows = r
            .records()
            .map(|rec| {
                rec.unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                    .iter()
                    .map(str::to_owned)
                    .collect()
            })
            .collect();
        Self { index, rows }
    }

    /// The column `name` as text.
    pub fn column(&self, name: &str) -> Vec<&str> {
        let i = *self
            .index
            .get(name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[i].as_str()).collect()
    }
}
