//! The design a trust model sees: numeric features standardised on the
//! training rows (a constant one contributes nothing), categorical features
//! one-hot, and the test (cycle and phase) as indicators of every test but
//! the first (the reference; the ridge leaves them unpenalised). With
//! `interactions`, every feature column is repeated once per test but the
//! reference, times that test's indicator (penalised, so a test's slope
//! departs from the shared one only as far as the evidence carries it).
//! The same encoding turns a new simulation into a design vector, and says
//! which of its levels the evidence never had.

use serde::{Deserialize, Serialize};

/// A numeric feature with the training mean and standard deviation.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Numeric {
    pub name: String,
    pub mean: f64,
    /// 0 when the feature is constant over the training rows.
    pub sd: f64,
}

/// A categorical feature with the levels the training rows had.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Categorical {
    pub name: String,
    pub levels: Vec<String>,
}

/// The encoding fitted on training rows.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Encoding {
    pub numeric: Vec<Numeric>,
    pub categorical: Vec<Categorical>,
    /// The tests of the training rows, sorted.
    pub tests: Vec<String>,
    /// Feature × test interaction columns in the design.
    #[serde(default)]
    pub interactions: bool,
}

/// One row's raw features, aligned with the evidence's feature names.
#[derive(Debug, Clone, PartialEq)]
pub struct RawFeatures<'a> {
    pub test: &'a str,
    pub numeric: &'a [f64],
    pub categorical: &'a [String],
}

/// A row encoded: the regression design (numeric, categorical one-hot, test
/// one-hot), and the part the domain distance uses (numeric and categorical,
/// not the test).
#[derive(Debug, Clone, PartialEq)]
pub struct Encoded {
    pub design: Vec<f64>,
    pub domain: Vec<f64>,
    /// A categorical level or the test the training rows never had.
    pub unseen: Vec<String>,
}

impl Encoding {
    /// Fits the encoding on rows; `numeric_names` and `categorical_names`
    /// name the columns of `RawFeatures::numeric` and `::categorical`.
    pub fn fit(
        numeric_names: &[String],
        categorical_names: &[String],
        rows: &[RawFeatures<'_>],
    ) -> Encoding {
        let n = rows.len().max(1) as f64;
        let numeric = numeric_names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let mean = rows.iter().map(|r| r.numeric[j]).sum::<f64>() / n;
                let var = rows
                    .iter()
                    .map(|r| (r.numeric[j] - mean).powi(2))
                    .sum::<f64>()
                    / n;
                let sd = var.sqrt();
                // Relative to the mean, so rounding noise is not a feature.
                let sd = if sd <= 1e-12 * mean.abs().max(1.0) {
                    0.0
                } else {
                    sd
                };
                Numeric {
                    name: name.clone(),
                    mean,
                    sd,
                }
            })
            .collect();
        let categorical = categorical_names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let mut levels: Vec<String> =
                    rows.iter().map(|r| r.categorical[j].clone()).collect();
                levels.sort();
                levels.dedup();
                Categorical {
                    name: name.clone(),
                    levels,
                }
            })
            .collect();
        let mut tests: Vec<String> = rows.iter().map(|r| r.test.to_string()).collect();
        tests.sort();
        tests.dedup();
        Encoding {
            numeric,
            categorical,
            tests,
            interactions: false,
        }
    }

    /// This encoding with feature × test interactions (or without).
    pub fn with_interactions(self, interactions: bool) -> Encoding {
        Encoding {
            interactions,
            ..self
        }
    }

    /// Length of a design vector.
    pub fn design_len(&self) -> usize {
        let interactions = if self.interactions {
            self.domain_len() * self.test_columns()
        } else {
            0
        };
        self.domain_len() + interactions + self.test_columns()
    }

    /// The test indicators at the end of a design vector (every test but
    /// the first).
    pub fn test_columns(&self) -> usize {
        self.tests.len().saturating_sub(1)
    }

    /// Length of a domain vector.
    pub fn domain_len(&self) -> usize {
        self.numeric.len()
            + self
                .categorical
                .iter()
                .map(|c| c.levels.len())
                .sum::<usize>()
    }

    /// Encodes a row. A level never seen gets no one-hot entry and is named
    /// in `unseen`.
    pub fn encode(&self, row: &RawFeatures<'_>) -> Encoded {
        let mut domain = Vec::with_capacity(self.domain_len());
        let mut unseen = Vec::new();
        for (f, &x) in self.numeric.iter().zip(row.numeric) {
            domain.push(if f.sd > 0.0 { (x - f.mean) / f.sd } else { 0.0 });
        }
        // One level apart is a distance of 1 (two entries of 1/√2 differ).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (c, level) in self.categorical.iter().zip(row.categorical) {
            let mut found = false;
            for l in &c.levels {
                let hit = l == level;
                found |= hit;
                domain.push(if hit { h } else { 0.0 });
            }
            if !found {
                unseen.push(format!("{} = {level}", c.name));
            }
        }
        let mut design = Vec::with_capacity(self.design_len());
        design.extend_from_slice(&domain);
        let indicators: Vec<f64> = self
            .tests
            .iter()
            .skip(1)
            .map(|t| if t == row.test { 1.0 } else { 0.0 })
            .collect();
        if self.interactions {
            for &ind in &indicators {
                design.extend(domain.iter().map(|x| x * ind));
            }
        }
        // The test indicators last: the ridge leaves the last columns free.
        design.extend_from_slice(&indicators);
        let found = self.tests.iter().any(|t| t == row.test);
        if !found {
            unseen.push(format!("test = {}", row.test));
        }
        Encoded {
            design,
            domain,
            unseen,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardises_numeric_one_hots_levels_and_names_unseen_ones() {
        let names = vec!["mass_kg".to_string(), "constant".to_string()];
        let cats = vec!["drive".to_string()];
        let fwd = vec!["fwd".to_string()];
        let awd = vec!["awd".to_string()];
        let rows = [
            RawFeatures {
                test: "hwfet",
                numeric: &[1000.0, 3.0],
                categorical: &fwd,
            },
            RawFeatures {
                test: "ftp75",
                numeric: &[2000.0, 3.0],
                categorical: &awd,
            },
        ];
        let e = Encoding::fit(&names, &cats, &rows);
        assert_eq!(e.numeric[0].mean, 1500.0);
        assert_eq!(e.numeric[0].sd, 500.0);
        assert_eq!(e.numeric[1].sd, 0.0);
        assert_eq!(e.tests, vec!["ftp75", "hwfet"]);
        let x = e.encode(&rows[0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        // ftp75 is the reference test: hwfet's indicator only.
        assert_eq!(x.design, vec![-1.0, 0.0, 0.0, h, 1.0]);
        assert_eq!(x.domain, vec![-1.0, 0.0, 0.0, h]);
        assert!(x.unseen.is_empty());
        let rwd = vec!["rwd".to_string()];
        let new = RawFeatures {
            test: "us06",
            numeric: &[2500.0, 3.0],
            categorical: &rwd,
        };
        let x = e.encode(&new);
        assert_eq!(x.design, vec![2.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(x.unseen, vec!["drive = rwd", "test = us06"]);
        // With interactions: the feature columns again times hwfet's
        // indicator, before the indicator.
        let i = e.clone().with_interactions(true);
        let x = i.encode(&rows[0]);
        assert_eq!(x.design, vec![-1.0, 0.0, 0.0, h, -1.0, 0.0, 0.0, h, 1.0]);
        assert_eq!(x.design.len(), i.design_len());
        let x = i.encode(&rows[1]);
        assert_eq!(x.design, vec![1.0, 0.0, h, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }
}
