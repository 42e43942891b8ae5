//! Recorded histories: `step`, `time_s`, then one column per probe, one row per recorded step.
//! The same CSV layout for every code (`ours_history.csv`, `yade_history.csv`,
//! `liggghts_history.csv`); numbers in shortest round-trip form (`{:e}` here, `%.17g` in the YADE
//! scripts, LIGGGHTS' 15 digits).

use super::HarnessError;
use std::path::Path;

/// A history: rows of `(step, time, values…)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct History {
    /// Probe column names (without `step` and `time_s`).
    pub columns: Vec<String>,
    pub steps: Vec<u64>,
    pub time: Vec<f64>,
    /// `rows[k][c]`: value of column `c` in row `k`.
    pub rows: Vec<Vec<f64>>,
}

impl History {
    pub fn new(columns: Vec<String>) -> Self {
        History {
            columns,
            ..Default::default()
        }
    }

    pub fn push(&mut self, step: u64, time: f64, values: Vec<f64>) {
        debug_assert_eq!(values.len(), self.columns.len());
        self.steps.push(step);
        self.time.push(time);
        self.rows.push(values);
    }

    pub fn len(&self) -> usize {
        self.steps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Index of column `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of column `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.index(name)?;
        Some(self.rows.iter().map(|r| r[c]).collect())
    }

    /// The CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("step,time_s");
        for c in &self.columns {
            s.push(',');
            s.push_str(c);
        }
        s.push('\n');
        for ((k, t), row) in self.steps.iter().zip(&self.time).zip(&self.rows) {
            s.push_str(&format!("{k},{t:e}"));
            for v in row {
                s.push_str(&format!(",{v:e}"));
            }
            s.push('\n');
        }
        s
    }

    /// Writes the CSV atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), HarnessError> {
        crate::io::atomic::write_atomic(path, self.to_csv().as_bytes())?;
        Ok(())
    }

    /// Reads a history CSV. A missing file is [`HarnessError::MissingFile`]; a malformed one names
    /// the file, line and field.
    pub fn read_csv(path: &Path) -> Result<History, HarnessError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                HarnessError::MissingFile {
                    path: path.to_path_buf(),
                }
            } else {
                HarnessError::Read {
                    path: path.to_path_buf(),
                    source: e,
                }
            }
        })?;
        Self::parse_csv(&text, path)
    }

    /// Parses CSV text (`path` only names the source in errors).
    pub fn parse_csv(text: &str, path: &Path) -> Result<History, HarnessError> {
        let bad = |line: u64, message: String| HarnessError::BadCsv {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| bad(1, e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        if header.len() < 2 || header[0] != "step" || header[1] != "time_s" {
            return Err(bad(
                1,
                format!(
                    "expected a header starting with \"step,time_s\", got \"{}\"",
                    header.join(",")
                ),
            ));
        }
        let mut h = History::new(header[2..].to_vec());
        for (k, rec) in rdr.records().enumerate() {
            let line = k as u64 + 2;
            let rec = rec.map_err(|e| bad(line, e.to_string()))?;
            if rec.len() != header.len() {
                return Err(bad(
                    line,
                    format!("expected {} fields, got {}", header.len(), rec.len()),
                ));
            }
            let num = |i: usize| -> Result<f64, HarnessError> {
                let s = &rec[i];
                s.parse::<f64>().map_err(|_| {
                    bad(
                        line,
                        format!("field '{}': expected a number, got \"{s}\"", header[i]),
                    )
                })
            };
            let step = num(0)?;
            if !(step >= 0.0 && step.fract() == 0.0) {
                return Err(bad(
                    line,
                    format!("field 'step': expected a whole number ≥ 0, got {}", &rec[0]),
                ));
            }
            if let Some(&prev) = h.steps.last() {
                if step as u64 <= prev {
                    return Err(bad(
                        line,
                        format!(
                            "field 'step': expected steps in increasing order, got {} after {prev}",
                            &rec[0]
                        ),
                    ));
                }
            }
            let t = num(1)?;
            let vals = (2..header.len()).map(num).collect::<Result<Vec<_>, _>>()?;
            // A NaN or an infinity in a reference is a run that went wrong, not a value to
            // compare against (a NaN would only turn the comparison into a failing NaN row).
            if let Some(i) = std::iter::once(t)
                .chain(vals.iter().copied())
                .position(|v| !v.is_finite())
            {
                return Err(bad(
                    line,
                    format!(
                        "field '{}': expected a finite number, got \"{}\"",
                        header[i + 1],
                        &rec[i + 1]
                    ),
                ));
            }
            h.push(step as u64, t, vals);
        }
        if h.is_empty() {
            return Err(bad(2, "the history has no rows".into()));
        }
        Ok(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_is_exact() {
        let mut h = History::new(vec!["a".into(), "b_N".into()]);
        h.push(0, 0.0, vec![1.0 / 3.0, -2.5e-300]);
        h.push(7, 7.0 * 5e-8, vec![f64::MAX, 0.1 + 0.2]);
        let back = History::parse_csv(&h.to_csv(), Path::new("x.csv")).unwrap();
        assert_eq!(back, h);
    }

    #[test]
    fn bad_csv_names_file_line_and_field() {
        let e = History::parse_csv("step,time_s,fn_N\n0,0,1\n1,1e-8,abc\n", Path::new("r.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.csv") && e.contains("line 3") && e.contains("fn_N"),
            "{e}"
        );
        let e = History::parse_csv("t,x\n", Path::new("r.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("step,time_s"), "{e}");
    }
}
