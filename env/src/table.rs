//! # table: open-loop servo tables, and flying them exactly
//!
//! The format both `policies eval --policy table:FILE.csv` reads and the
//! firmware export writes, and the flight of a table with a step boundary at
//! every row ([`drive_table`], [`fly_table`]): a table's switches fall between
//! control steps, and fixed steps across a switch cost up to 0.8° of flip
//! (`docs/model.md`).
//!
//! CSV: first line exactly `t_s,servo2,servo3,servo5,servo7,servo9`; each row gives
//! the commanded servo rates in rad/s at the servo side (the legs' joints turn at
//! servo rate / 0.607), held from that row's `t_s` until the next row's; the last
//! row holds to the end. Before the first row the servos are commanded to rest.

use crate::flight::{Flight, FlightConfig, FlightError, FlightSummary, Release};
use crate::model::RobotModel;
use std::fmt::Write as _;
use std::path::Path;

/// The header line of a servo table CSV.
pub const TABLE_HEADER: &str = "t_s,servo2,servo3,servo5,servo7,servo9";

/// Why a table was refused. Line numbers count from 1 (the header).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TableError {
    #[error("line 1: header must be `{TABLE_HEADER}`, got `{0}`")]
    Header(String),
    #[error("line {line}: expected 6 comma-separated values, got {got}")]
    Columns { line: usize, got: usize },
    #[error("line {line}: column {column}: `{text}` is not a number")]
    NotNumber {
        line: usize,
        column: &'static str,
        text: String,
    },
    #[error("line {line}: column {column}: {value} is not finite")]
    NotFinite {
        line: usize,
        column: &'static str,
        value: f64,
    },
    #[error("line {line}: t_s = {t} must be greater than the previous row's {prev}")]
    NotIncreasing { line: usize, t: f64, prev: f64 },
    #[error("line {line}: t_s = {t} must be >= 0")]
    NegativeTime { line: usize, t: f64 },
    #[error("the table has no rows")]
    Empty,
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// An error in the table read from `path`.
    #[error("{path}: {error}")]
    In {
        path: String,
        error: Box<TableError>,
    },
}

const COLUMNS: [&str; 6] = ["t_s", "servo2", "servo3", "servo5", "servo7", "servo9"];

/// A piecewise-constant schedule of servo rate commands (servo side, rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct ServoTable {
    /// Row start times, s, strictly increasing, ≥ 0.
    pub times_s: Vec<f64>,
    /// Servo rates held from the matching time, order servo 2, 3, 5, 7, 9.
    pub rates: Vec<[f64; 5]>,
}

impl ServoTable {
    /// A table from rows, checked like a CSV file (row k is "line k + 2").
    pub fn new(times_s: Vec<f64>, rates: Vec<[f64; 5]>) -> Result<Self, TableError> {
        assert_eq!(times_s.len(), rates.len(), "one rate row per time");
        if times_s.is_empty() {
            return Err(TableError::Empty);
        }
        for (k, (&t, r)) in times_s.iter().zip(&rates).enumerate() {
            let line = k + 2;
            if !t.is_finite() {
                return Err(TableError::NotFinite {
                    line,
                    column: COLUMNS[0],
                    value: t,
                });
            }
            if t < 0.0 {
                return Err(TableError::NegativeTime { line, t });
            }
            if k > 0 && t <= times_s[k - 1] {
                return Err(TableError::NotIncreasing {
                    line,
                    t,
                    prev: times_s[k - 1],
                });
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(TableError::NotFinite {
                    line,
                    column: COLUMNS[j + 1],
                    value: r[j],
                });
            }
        }
        Ok(ServoTable { times_s, rates })
    }

    /// The command in force at time t (zeros before the first row).
    pub fn command_at(&self, t: f64) -> [f64; 5] {
        match self.times_s.partition_point(|&s| s <= t) {
            0 => [0.0; 5],
            k => self.rates[k - 1],
        }
    }

    /// The schedule as a controller with a latency of `delay_s` flies it:
    /// every row takes effect `delay_s` late, and the servos rest until the
    /// first one does, as [`crate::CatEnv::step`] applies each command one
    /// release's latency into its control period.
    pub fn delayed(&self, delay_s: f64) -> ServoTable {
        assert!(
            delay_s.is_finite() && delay_s >= 0.0,
            "a latency is finite and >= 0 s, not {delay_s}"
        );
        ServoTable {
            times_s: self.times_s.iter().map(|t| t + delay_s).collect(),
            rates: self.rates.clone(),
        }
    }

    /// The mirror image of the schedule (both twists reversed,
    /// [`crate::spaces::MIRROR_ACT_SIGN`]): flown from the mirrored release,
    /// it gives the mirrored flight.
    pub fn mirrored(&self) -> ServoTable {
        let sign = crate::spaces::MIRROR_ACT_SIGN;
        ServoTable {
            times_s: self.times_s.clone(),
            rates: self
                .rates
                .iter()
                .map(|r| std::array::from_fn(|j| f64::from(sign[j]) * r[j]))
                .collect(),
        }
    }

    /// What flying this table on `model` will assume that the table does not
    /// say: commands past a servo's rate limit are held to it, and the servos
    /// rest before the first row. One line per assumption, for stderr.
    pub fn assumptions(&self, model: &crate::model::RobotModel) -> Vec<String> {
        let mut out = Vec::new();
        if self.times_s[0] > 0.0 {
            out.push(format!(
                "the table's first row is at t_s = {} s: the servos are commanded to rest before it",
                self.times_s[0]
            ));
        }
        let limits = model.servos.rate_limit_rad_s;
        for j in 0..5 {
            let over = (0..self.len()).find(|&k| self.rates[k][j].abs() > limits[j]);
            if let Some(k) = over {
                out.push(format!(
                    "line {}: {} = {} rad/s is past the servo's limit: held to ±{} rad/s (and so is every such row)",
                    k + 2,
                    COLUMNS[j + 1],
                    crate::model::readable(self.rates[k][j]),
                    limits[j]
                ));
            }
        }
        out
    }

    /// The servos (action indices) that some row commands past `model`'s rate limit.
    pub fn servos_past_limits(&self, model: &crate::model::RobotModel) -> Vec<usize> {
        let limits = model.servos.rate_limit_rad_s;
        (0..5)
            .filter(|&j| self.rates.iter().any(|r| r[j].abs() > limits[j]))
            .collect()
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// Whether the table has no rows (never true for a checked table).
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// Parse the CSV format, refusing a malformed file with its line number.
    pub fn from_csv_str(text: &str) -> Result<Self, TableError> {
        // A UTF-8 byte-order mark (spreadsheets write one) is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text.lines();
        let header = lines.next().unwrap_or("").trim();
        if header != TABLE_HEADER {
            return Err(TableError::Header(header.to_string()));
        }
        let mut times = Vec::new();
        let mut rates = Vec::new();
        for (k, raw) in lines.enumerate() {
            let line = k + 2;
            let raw = raw.trim();
            if raw.is_empty() {
                continue;
            }
            let fields: Vec<&str> = raw.split(',').map(str::trim).collect();
            if fields.len() != 6 {
                return Err(TableError::Columns {
                    line,
                    got: fields.len(),
                });
            }
            let mut vals = [0.0; 6];
            for (c, f) in fields.iter().enumerate() {
                let v: f64 = f.parse().map_err(|_| TableError::NotNumber {
                    line,
                    column: COLUMNS[c],
                    text: f.to_string(),
                })?;
                if !v.is_finite() {
                    return Err(TableError::NotFinite {
                        line,
                        column: COLUMNS[c],
                        value: v,
                    });
                }
                vals[c] = v;
            }
            if vals[0] < 0.0 {
                return Err(TableError::NegativeTime { line, t: vals[0] });
            }
            if let Some(&prev) = times.last() {
                if vals[0] <= prev {
                    return Err(TableError::NotIncreasing {
                        line,
                        t: vals[0],
                        prev,
                    });
                }
            }
            times.push(vals[0]);
            rates.push([vals[1], vals[2], vals[3], vals[4], vals[5]]);
        }
        if times.is_empty() {
            return Err(TableError::Empty);
        }
        Ok(ServoTable {
            times_s: times,
            rates,
        })
    }

    /// The table as CSV text. Values are written with Rust's shortest
    /// round-trip formatting, so reading it back gives the same table bit for bit.
    pub fn to_csv_string(&self) -> String {
        let mut s = String::from(TABLE_HEADER);
        s.push('\n');
        for (t, r) in self.times_s.iter().zip(&self.rates) {
            let _ = writeln!(
                s,
                "{t:?},{:?},{:?},{:?},{:?},{:?}",
                r[0], r[1], r[2], r[3], r[4]
            );
        }
        s
    }

    /// Read a CSV file.
    pub fn load(path: &Path) -> Result<Self, TableError> {
        let text = std::fs::read_to_string(path).map_err(|e| TableError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_csv_str(&text).map_err(|e| TableError::In {
            path: path.display().to_string(),
            error: Box::new(e),
        })
    }

    /// Write a CSV file atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), TableError> {
        crate::io::write_atomic(path, self.to_csv_string().as_bytes()).map_err(|e| TableError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// How a release ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// The 2 m drop: fly until touch-down (or `max_time_s` if it never lands).
    TouchDown { max_time_s: f64 },
    /// No ground: fly to this time.
    FreeFall { time_s: f64 },
}

impl Ending {
    /// The model's 2 m drop, with a 3 s cap on the flight.
    pub const DROP: Ending = Ending::TouchDown { max_time_s: 3.0 };
}

/// Drive `flight` with `table` until `t_end` or touch-down.
pub fn drive_table(flight: &mut Flight, table: &ServoTable, t_end: f64) -> Result<(), FlightError> {
    while flight.touchdown().is_none() && t_end - flight.time_s() > 1e-13 {
        let t = flight.time_s();
        // The flight's clock may stop an ulp short of a row: the row in force and
        // the next switch come from one tolerant index.
        let k = table.times_s.partition_point(|&s| s <= t + 1e-12);
        flight.set_servo_rates(&if k == 0 { [0.0; 5] } else { table.rates[k - 1] })?;
        let next = table
            .times_s
            .get(k)
            .copied()
            .unwrap_or(f64::INFINITY)
            .min(t_end);
        flight.advance(next - t);
    }
    Ok(())
}

/// One release flown with an open-loop table; the figures of `docs/model.md`.
pub fn fly_table(
    model: &RobotModel,
    release: &Release,
    table: &ServoTable,
    ending: Ending,
    max_step_s: f64,
) -> Result<(FlightSummary, Flight), FlightError> {
    let (ground, t_end) = match ending {
        Ending::TouchDown { max_time_s } => (true, max_time_s),
        Ending::FreeFall { time_s } => (false, time_s),
    };
    let cfg = FlightConfig {
        max_step_s,
        ground,
        ..FlightConfig::default()
    };
    let mut flight = Flight::new(model, release, cfg)?;
    drive_table(&mut flight, table, t_end)?;
    Ok((flight.summary(), flight))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let t = ServoTable::new(
            vec![0.0, 0.1309, 0.5],
            vec![
                [4.856, 4.856, 12.56, 0.0, 12.56],
                [0.1 + 0.2, 0.0, 1e-17, -7.48, 3.0],
                [0.0; 5],
            ],
        )
        .unwrap();
        assert_eq!(ServoTable::from_csv_str(&t.to_csv_string()).unwrap(), t);
        assert_eq!(t.command_at(0.2)[3], -7.48);
        assert_eq!(t.command_at(0.5), [0.0; 5]);
    }

    #[test]
    fn a_byte_order_mark_is_read_past_and_assumptions_are_said() {
        let text = format!("\u{feff}{TABLE_HEADER}\n0.1,1e300,0,0,0,0\n");
        let t = ServoTable::from_csv_str(&text).unwrap();
        let said = t.assumptions(&crate::model::RobotModel::paper());
        assert_eq!(said.len(), 2, "{said:?}");
        assert!(said[0].contains("first row is at t_s = 0.1"), "{}", said[0]);
        assert!(
            said[1].contains("servo2 = 1e300") && said[1].contains("±15"),
            "{}",
            said[1]
        );
        let fine = ServoTable::new(vec![0.0], vec![[1.0; 5]]).unwrap();
        assert!(fine
            .assumptions(&crate::model::RobotModel::paper())
            .is_empty());
    }

    #[test]
    fn malformed_files_are_refused_with_their_line() {
        let h = TABLE_HEADER;
        assert!(matches!(
            ServoTable::from_csv_str("t,a,b,c,d,e\n0,0,0,0,0,0"),
            Err(TableError::Header(_))
        ));
        assert_eq!(
            ServoTable::from_csv_str(&format!("{h}\n0,0,0,0,0,0\n0.1,0,x,0,0,0")),
            Err(TableError::NotNumber {
                line: 3,
                column: "servo3",
                text: "x".into()
            })
        );
        assert!(matches!(
            ServoTable::from_csv_str(&format!("{h}\n0,0,0,0,inf,0")),
            Err(TableError::NotFinite {
                line: 2,
                column: "servo7",
                ..
            })
        ));
        assert!(matches!(
            ServoTable::from_csv_str(&format!("{h}\n0,0,0,0,NaN,0")),
            Err(TableError::NotFinite { line: 2, .. })
        ));
        assert!(matches!(
            ServoTable::from_csv_str(&format!("{h}\n0.2,0,0,0,0,0\n0.2,0,0,0,0,0")),
            Err(TableError::NotIncreasing { line: 3, .. })
        ));
        assert!(matches!(
            ServoTable::from_csv_str(&format!("{h}\n0,0,0,0,0")),
            Err(TableError::Columns { line: 2, got: 5 })
        ));
        assert_eq!(ServoTable::from_csv_str(h), Err(TableError::Empty));
    }
}
