//! A campaign file: its base scenario, what varies (grid axes and random draws of any
//! scenario key), the figures to collect and what a run must meet to count as a success;
//! and the runs it makes, each a list of `--set`s, the same for every reading of the file.

use rand::SeedableRng;
use rand_distr::Distribution;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// `[campaign]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawHead {
    /// The campaign's name (default: the file's stem).
    name: Option<String>,
    /// The base scenario, relative to the campaign file.
    scenario: PathBuf,
    /// Runs per point of the grid, each with fresh draws (default 1).
    #[serde(default = "one")]
    draws: u64,
    /// The draws' seed (default 0).
    #[serde(default)]
    seed: u64,
    /// Summary figures to collect, by their path in the JSON summary
    /// (`tracking.position_rms_m`).
    #[serde(default)]
    figures: Vec<String>,
    /// Changes every run makes (`KEY=VALUE`, as `--set`).
    #[serde(default)]
    set: Vec<String>,
}

fn one() -> u64 {
    1
}

/// One `[[vary]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawVary {
    key: String,
    /// A grid axis: these values, in turn.
    values: Option<Vec<toml::Value>>,
    /// A draw: uniform on [lo, hi].
    uniform: Option<[f64; 2]>,
    /// A draw: normal of [mean, standard deviation].
    normal: Option<[f64; 2]>,
    /// A draw: a uniform integer in [lo, hi].
    integers: Option<[i64; 2]>,
}

/// One `[[success]]`: a bound on a figure.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Success {
    /// The figure's path in the summary.
    pub figure: String,
    /// At most this.
    pub at_most: Option<f64>,
    /// At least this.
    pub at_least: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    campaign: RawHead,
    #[serde(default)]
    vary: Vec<RawVary>,
    #[serde(default)]
    success: Vec<Success>,
}

/// What varies along one key.
#[derive(Debug, Clone, PartialEq)]
pub enum Vary {
    /// A grid axis.
    Values(Vec<toml::Value>),
    /// Uniform on [lo, hi].
    Uniform(f64, f64),
    /// Normal (mean, standard deviation).
    Normal(f64, f64),
    /// A uniform integer in [lo, hi].
    Integers(i64, i64),
}

/// A campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Its name.
    pub name: String,
    /// The campaign file.
    pub file: PathBuf,
    /// The base scenario (as found from the working directory).
    pub scenario: PathBuf,
    /// Runs per grid point.
    pub draws: u64,
    /// The draws' seed.
    pub seed: u64,
    /// Figures collected.
    pub figures: Vec<String>,
    /// Changes every run makes.
    pub set: Vec<String>,
    /// What varies, in file order.
    pub vary: Vec<(String, Vary)>,
    /// The bounds a run must meet beyond its scenario's expectations.
    pub success: Vec<Success>,
}

/// One run of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Its index, 0-based.
    pub index: u64,
    /// Its varied values, one per `[[vary]]`, as TOML text.
    pub values: Vec<String>,
    /// Its `--set`s: the campaign's, then one per varied key.
    pub sets: Vec<String>,
}

impl Campaign {
    /// Reads and checks the campaign at `file` (the runs' scenarios are checked by
    /// [`Campaign::runs`]'s caller, which parses each).
    pub fn load(file: &Path) -> Result<Self, String> {
        let name = file.display();
        let text = std::fs::read_to_string(file).map_err(|e| format!("{name}: {e}"))?;
        let raw: RawCampaign =
            toml::from_str(&text).map_err(|e| format!("{name}: {}", e.message().trim()))?;
        let h = raw.campaign;
        let base = file.parent().unwrap_or(Path::new("."));
        let scenario = tidy(&base.join(&h.scenario));
        if !scenario.is_file() {
            return Err(format!(
                "{name}: campaign.scenario: {} is not a file (relative to the campaign file)",
                scenario.display()
            ));
        }
        if h.draws == 0 {
            return Err(format!("{name}: campaign.draws must be at least 1"));
        }
        let mut vary = Vec::new();
        for (i, v) in raw.vary.into_iter().enumerate() {
            let at = format!("{name}: vary[{i}] ({})", v.key);
            let kinds = [
                v.values.is_some(),
                v.uniform.is_some(),
                v.normal.is_some(),
                v.integers.is_some(),
            ];
            if kinds.iter().filter(|k| **k).count() != 1 {
                return Err(format!(
                    "{at}: give one of values, uniform, normal or integers"
                ));
            }
            if vary.iter().any(|(k, _)| *k == v.key) {
                return Err(format!("{at}: the key is varied twice"));
            }
            let finite = |a: [f64; 2]| a.iter().all(|x| x.is_finite());
            let kind = if let Some(values) = v.values {
                if values.is_empty() {
                    return Err(format!("{at}: values is empty"));
                }
                Vary::Values(values)
            } else if let Some([lo, hi]) = v.uniform {
                if !finite([lo, hi]) || lo > hi {
                    return Err(format!("{at}: uniform must be [lo, hi] with lo <= hi"));
                }
                Vary::Uniform(lo, hi)
            } else if let Some([mean, sd]) = v.normal {
                if !finite([mean, sd]) || sd < 0.0 {
                    return Err(format!(
                        "{at}: normal must be [mean, standard deviation >= 0]"
                    ));
                }
                Vary::Normal(mean, sd)
            } else if let Some([lo, hi]) = v.integers {
                if lo > hi {
                    return Err(format!("{at}: integers must be [lo, hi] with lo <= hi"));
                }
                Vary::Integers(lo, hi)
            } else {
                unreachable!("one kind was given")
            };
            vary.push((v.key, kind));
        }
        for (i, s) in raw.success.iter().enumerate() {
            if s.at_most.is_none() && s.at_least.is_none() {
                return Err(format!(
                    "{name}: success[{i}] ({}): give at-most or at-least",
                    s.figure
                ));
            }
        }
        Ok(Self {
            name: h.name.unwrap_or_else(|| {
                file.file_stem()
                    .map_or("campaign".into(), |s| s.to_string_lossy().into_owned())
            }),
            file: file.to_path_buf(),
            scenario,
            draws: h.draws,
            seed: h.seed,
            figures: h.figures,
            set: h.set,
            vary,
            success: raw.success,
        })
    }

    /// How many runs it makes: the grid's points times the draws.
    pub fn len(&self) -> u64 {
        let grid: u64 = self
            .vary
            .iter()
            .map(|(_, v)| match v {
                Vary::Values(values) => values.len() as u64,
                _ => 1,
            })
            .product();
        grid * self.draws
    }

    /// Run `index`: its grid point (the first axis slowest) and its draws, from a generator
    /// seeded by the campaign's seed and the index alone (a run is the same whichever runs
    /// before it, on whichever machine).
    pub fn run(&self, index: u64) -> Run {
        let mut point = index / self.draws;
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(
            self.seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        // The grid's axes, last fastest.
        let mut picks = vec![0usize; self.vary.len()];
        for (i, (_, v)) in self.vary.iter().enumerate().rev() {
            if let Vary::Values(values) = v {
                let n = values.len() as u64;
                picks[i] = (point % n) as usize;
                point /= n;
            }
        }
        let mut values = Vec::new();
        let mut sets = self.set.clone();
        for (i, (key, v)) in self.vary.iter().enumerate() {
            let value = match v {
                Vary::Values(vs) => vs[picks[i]].to_string(),
                Vary::Uniform(lo, hi) => {
                    let x = if lo == hi {
                        *lo
                    } else {
                        rand_distr::Uniform::new_inclusive(*lo, *hi)
                            .map_or(*lo, |d| d.sample(&mut rng))
                    };
                    float(x)
                }
                Vary::Normal(mean, sd) => {
                    let x =
                        rand_distr::Normal::new(*mean, *sd).map_or(*mean, |d| d.sample(&mut rng));
                    float(x)
                }
                Vary::Integers(lo, hi) => {
                    let x = rand_distr::Uniform::new_inclusive(*lo, *hi)
                        .map_or(*lo, |d| d.sample(&mut rng));
                    x.to_string()
                }
            };
            sets.push(format!("{key}={value}"));
            values.push(value);
        }
        Run {
            index,
            values,
            sets,
        }
    }
}

/// `p` with its `a/../` steps taken (`campaigns/../scenarios/x.toml` is
/// `scenarios/x.toml`), as the commands the report prints name it.
fn tidy(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// A float as TOML that reads back to the same bits (Rust's shortest round-trip form,
/// always with a point or an exponent).
fn float(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'i', 'N']) {
        s
    } else {
        format!("{s}.0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn campaign(text: &str) -> Result<Campaign, String> {
        let dir = std::env::temp_dir().join(format!("fs-campaign-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
        let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-a.toml");
        let file = dir.join(format!("c{}.toml", text.len()));
        std::fs::write(
            &file,
            format!(
                "[campaign]\nscenario = {:?}\n{text}",
                scenario.display().to_string()
            ),
        )
        .map_err(|e| e.to_string())?;
        let c = Campaign::load(&file);
        let _ = std::fs::remove_file(&file);
        c
    }

    /// The grid's points in order (the last axis fastest), each `draws` times, the draws
    /// within their bounds, a run the same however often it is made, and a float's text
    /// reading back to its bits.
    #[test]
    fn a_campaign_makes_its_grid_times_its_draws_the_same_every_time() {
        let c = campaign(
            "draws = 3\nseed = 5\n[[vary]]\nkey = \"a\"\nvalues = [1, 2]\n\
             [[vary]]\nkey = \"b\"\nuniform = [0.5, 1.5]\n\
             [[vary]]\nkey = \"c\"\nvalues = [\"x\", \"y\", \"z\"]\n\
             [[vary]]\nkey = \"d\"\nintegers = [0, 9]\n",
        )
        .expect("a campaign");
        assert_eq!(c.len(), 2 * 3 * 3);
        let runs: Vec<Run> = (0..c.len()).map(|k| c.run(k)).collect();
        let grid: Vec<(String, String)> = runs
            .iter()
            .map(|r| (r.values[0].clone(), r.values[2].clone()))
            .collect();
        assert_eq!(grid[0], ("1".into(), "\"x\"".into()));
        assert_eq!(grid[2], ("1".into(), "\"x\"".into()));
        assert_eq!(grid[3], ("1".into(), "\"y\"".into()));
        assert_eq!(grid[9], ("2".into(), "\"x\"".into()));
        assert_eq!(grid[17], ("2".into(), "\"z\"".into()));
        for r in &runs {
            let b: f64 = r.values[1].parse().expect("a float");
            assert!((0.5..=1.5).contains(&b), "{b}");
            assert_eq!(float(b), r.values[1], "round trip");
            let d: i64 = r.values[3].parse().expect("an integer");
            assert!((0..=9).contains(&d));
            assert_eq!(r.sets[1], format!("b={}", r.values[1]));
            assert_eq!(*r, c.run(r.index), "the same run again");
        }
        // The draws differ between runs of one grid point, and with the seed.
        assert_ne!(runs[0].values[1], runs[1].values[1]);
        let other = campaign(
            "draws = 3\nseed = 6\n[[vary]]\nkey = \"a\"\nvalues = [1, 2]\n\
             [[vary]]\nkey = \"b\"\nuniform = [0.5, 1.5]\n",
        )
        .expect("a campaign");
        assert_ne!(other.run(0).values[1], runs[0].values[1]);
        assert_eq!(float(1.0), "1.0");
        assert_eq!(float(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(float(-2.5e-12), "-2.5e-12");
        assert_eq!(
            tidy(Path::new("campaigns/../scenarios/./a.toml")),
            Path::new("scenarios/a.toml")
        );
        assert_eq!(tidy(Path::new("../x/../y.toml")), Path::new("../y.toml"));
    }

    /// A normal draw: its sample mean and spread near the asked ones over many runs.
    #[test]
    fn normal_draws_have_their_mean_and_spread() {
        let c = campaign("draws = 4000\n[[vary]]\nkey = \"m\"\nnormal = [1.0, 0.1]\n")
            .expect("a campaign");
        let x: Vec<f64> = (0..c.len())
            .map(|k| c.run(k).values[0].parse().expect("a float"))
            .collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt();
        // Standard errors: 0.1 / sqrt(4000) = 0.0016 for the mean, about 0.0011 for the sd.
        assert!((mean - 1.0).abs() < 0.006, "{mean}");
        assert!((sd - 0.1).abs() < 0.005, "{sd}");
    }

    /// A bad campaign names what is wrong.
    #[test]
    fn a_bad_campaign_names_what_is_wrong() {
        let err = |t: &str| campaign(t).err().unwrap_or_default();
        assert!(err("draws = 0\n").contains("draws must be at least 1"));
        assert!(err("[[vary]]\nkey = \"a\"\n").contains("vary[0] (a): give one of"));
        assert!(err("[[vary]]\nkey = \"a\"\nuniform = [2.0, 1.0]\n").contains("lo <= hi"),);
        assert!(err("[[vary]]\nkey = \"a\"\nnormal = [1.0, -1.0]\n").contains("deviation"));
        assert!(
            err("[[vary]]\nkey = \"a\"\nvalues = [1]\n[[vary]]\nkey = \"a\"\nvalues = [2]\n")
                .contains("varied twice")
        );
        assert!(err("bogus = 1\n").contains("unknown field `bogus`"));
        assert!(err("[[success]]\nfigure = \"x\"\n").contains("give at-most or at-least"));
    }
}
