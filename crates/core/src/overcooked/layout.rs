//! An Overcooked kitchen: the grid of the 2019 study (Carroll et al., NeurIPS 2019), its floor
//! cells and the tiles a chef can interact with.
//!
//! Grid characters: `' '` floor, `'1'` / `'2'` floor where chef 0 / 1 starts, `'X'` counter,
//! `'P'` pot, `'O'` onion dispenser, `'D'` dish dispenser, `'S'` serving window. Positions are
//! `(x, y)` = (column, row); orientations `north, south, east, west` (0..3) as in the data.

use crate::error::{CoreError, Result};

/// The five kitchens of the study, with the grids the people played on (the data's
/// `layout` column; `forced_coordination` and `counter_circuit` are its `random0` / `random3`).
pub const LAYOUTS: [(&str, &[&str]); 5] = [
    ("cramped_room", &["XXPXX", "O  2O", "X1  X", "XDXSX"]),
    (
        "asymmetric_advantages",
        &[
            "XXXXXXXXX",
            "O XSXOX S",
            "X   P 1 X",
            "X2  P   X",
            "XXXDXDXXX",
        ],
    ),
    (
        "coordination_ring",
        &["XXXPX", "X 1 P", "D2X X", "O   X", "XOSXX"],
    ),
    (
        "forced_coordination",
        &["XXXPX", "O X1P", "O2X X", "D X X", "XXXSX"],
    ),
    (
        "counter_circuit",
        &["XXXPPXXX", "X      X", "D XXXX S", "X2    1X", "XXXOOXXX"],
    ),
];

/// The most pots and counters a kitchen may have (the state keeps fixed-size arrays).
pub const MAX_POTS: usize = 4;
pub const MAX_COUNTERS: usize = 64;
/// The most floor cells (cell indices fit a byte).
pub const MAX_CELLS: usize = 250;

/// `(dx, dy)` of the orientations north, south, east, west.
pub const DIRS: [(i32, i32); 4] = [(0, -1), (0, 1), (1, 0), (-1, 0)];

/// What a tile is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tile {
    Floor,
    /// A counter, with its index among the kitchen's counters.
    Counter(u8),
    /// A pot, with its index among the kitchen's pots.
    Pot(u8),
    Onions,
    Dishes,
    Serve,
}

/// A parsed kitchen.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub name: String,
    pub width: usize,
    pub height: usize,
    /// `tiles[y * width + x]`.
    pub tiles: Vec<Tile>,
    /// Floor cells in row-major order (the dataset's cell numbering), `(x, y)`.
    pub cells: Vec<(u8, u8)>,
    /// `cell_of[y * width + x]`: the floor cell index there, or `u8::MAX`.
    pub cell_of: Vec<u8>,
    /// `(x, y)` of each pot / counter, by index.
    pub pots: Vec<(u8, u8)>,
    pub counters: Vec<(u8, u8)>,
    /// Start cells of chef 0 and chef 1.
    pub start: [u8; 2],
    /// `neighbour[cell * 4 + o]`: the cell one step in direction `o`, or `u8::MAX` when that
    /// tile is not floor (moving there only turns the chef).
    pub neighbour: Vec<u8>,
}

impl Layout {
    /// One of [`LAYOUTS`] by name.
    pub fn named(name: &str) -> Result<Self> {
        match LAYOUTS.iter().find(|(n, _)| *n == name) {
            Some((n, g)) => Self::from_grid(n, g),
            None => Err(CoreError::config(
                "layout",
                format!(
                    "unknown layout '{name}'; choose from {:?}",
                    LAYOUTS.iter().map(|l| l.0).collect::<Vec<_>>()
                ),
            )),
        }
    }

    /// Parse a grid (rows of equal length, two start cells, a border of non-floor tiles).
    pub fn from_grid(name: &str, grid: &[&str]) -> Result<Self> {
        let bad = |m: String| Err(CoreError::config("grid", m));
        let height = grid.len();
        let width = grid.first().map_or(0, |r| r.chars().count());
        if height < 3 || width < 3 || grid.iter().any(|r| r.chars().count() != width) {
            return bad(format!(
                "rows must be at least 3 and of one length, got {grid:?}"
            ));
        }
        let (mut tiles, mut cells, mut pots, mut counters) = (vec![], vec![], vec![], vec![]);
        let mut cell_of = vec![u8::MAX; width * height];
        let mut start = [u8::MAX; 2];
        for (y, row) in grid.iter().enumerate() {
            for (x, ch) in row.chars().enumerate() {
                let border = x == 0 || y == 0 || x + 1 == width || y + 1 == height;
                let tile = match ch {
                    ' ' | '1' | '2' if border => {
                        return bad(format!("floor at the border ({x}, {y}) of {grid:?}"))
                    }
                    ' ' | '1' | '2' => {
                        if cells.len() >= MAX_CELLS {
                            return bad(format!("more than {MAX_CELLS} floor cells"));
                        }
                        cell_of[y * width + x] = cells.len() as u8;
                        if ch != ' ' {
                            let p = (ch as u8 - b'1') as usize;
                            if start[p] != u8::MAX {
                                return bad(format!("two start cells of chef {}", p + 1));
                            }
                            start[p] = cells.len() as u8;
                        }
                        cells.push((x as u8, y as u8));
                        Tile::Floor
                    }
                    'X' => {
                        counters.push((x as u8, y as u8));
                        Tile::Counter((counters.len() - 1) as u8)
                    }
                    'P' => {
                        pots.push((x as u8, y as u8));
                        Tile::Pot((pots.len() - 1) as u8)
                    }
                    'O' => Tile::Onions,
                    'D' => Tile::Dishes,
                    'S' => Tile::Serve,
                    other => return bad(format!("unknown tile '{other}' at ({x}, {y})")),
                };
                tiles.push(tile);
            }
        }
        if start.contains(&u8::MAX) {
            return bad("the grid needs the start cells '1' and '2'".into());
        }
        if pots.is_empty() || pots.len() > MAX_POTS || counters.len() > MAX_COUNTERS {
            return bad(format!(
                "needs 1..={MAX_POTS} pots and at most {MAX_COUNTERS} counters, got {} and {}",
                pots.len(),
                counters.len()
            ));
        }
        let mut neighbour = vec![u8::MAX; cells.len() * 4];
        for (c, &(x, y)) in cells.iter().enumerate() {
            for (o, (dx, dy)) in DIRS.iter().enumerate() {
                let (nx, ny) = ((x as i32 + dx) as usize, (y as i32 + dy) as usize);
                neighbour[c * 4 + o] = cell_of[ny * width + nx];
            }
        }
        Ok(Layout {
            name: name.to_string(),
            width,
            height,
            tiles,
            cells,
            cell_of,
            pots,
            counters,
            start,
            neighbour,
        })
    }

    #[inline]
    pub fn tile(&self, x: u8, y: u8) -> Tile {
        self.tiles[y as usize * self.width + x as usize]
    }

    /// The tile a chef on `cell` facing `o` interacts with, and its position.
    #[inline]
    pub fn facing(&self, cell: u8, o: u8) -> (Tile, (u8, u8)) {
        let (x, y) = self.cells[cell as usize];
        let (dx, dy) = DIRS[o as usize];
        let (fx, fy) = ((x as i32 + dx) as u8, (y as i32 + dy) as u8);
        (self.tile(fx, fy), (fx, fy))
    }

    /// The floor cell at `(x, y)`, if any.
    pub fn cell_at(&self, x: i64, y: i64) -> Option<u8> {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return None;
        }
        let c = self.cell_of[y as usize * self.width + x as usize];
        (c != u8::MAX).then_some(c)
    }

    pub fn num_cells(&self) -> usize {
        self.cells.len()
    }
}
